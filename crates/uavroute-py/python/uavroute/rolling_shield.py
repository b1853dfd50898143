"""The rolling wall shield inside an exported policy's graph (needs torch).

A policy trained with roll dynamics flies on an aircraft whose first turn begins only
after the command delay and the roll-in, so near a wall the turn it chooses can bulge
out of the area. The shield lets the policy choose only among the maneuvers after
which a hard turn's circle, rolled into, still fits inside the walls, when any does
(the route shield's rule, docs/missions.md, for an aircraft that rolls), and also
pursuit's own choice where pursuit flown on from it captures the target inside the
walls: a circle that can be flown for ever is more than a win needs, and near a wall
that pursuit clears on its way in the margins alone forbid winning turns and cost a
decision or two. The lookahead is the Rust ``sim::rolling_walls``
(``TaskCore.rolling_wall_margins``) and the continuation the Rust
``policy::RollingShield`` (``TaskCore.pursuit_capture``); this module restates both as
tensor ops so that the policy file carries them: every consumer of the TorchScript
policy (``uavroute eval``, the Python envs, the JSBSim check) flies the shielded
policy. ``scripts/tests/test_rolling_shield.py`` checks it against the Rust.

With a ``pursuit_prior`` K the shield adds K to the Q-value of pursuit's choice where
it is allowed: the critic then overrides pursuit only where it values another maneuver
by more than K. The F-16 critics disagree with pursuit on a third of the decisions in
open flight, over small corrections that cost 0.04 decisions a win (docs/jsbsim.md).
With ``keep_winning_pursuit`` the critic's override stands only where pursuit flown on
from its own choice by the aircraft at the centre of the roll ranges (the nominal one:
configs/f16.yaml's ranges are centred near the JSBSim F-16's fit) does not capture: where
it does, pursuit's course is a win already, and the critics' overrides there cost time,
while those where pursuit loses win episodes (docs/jsbsim.md).

The margins and the shield's continuation are the slowest aircraft's the config's roll
ranges allow (the keep rule's continuation is the centre aircraft's, a prediction for an
aircraft near it and no bound for any): exact for the slowest,
pessimistic for a faster one but not a bound (docs/jsbsim.md). They are integrated on a
time grid (the trapezoid rule every ``sample_s``, the continuation every
:data:`CONTINUATION_SAMPLE_S`) with the roll model's closed-form bank, vectorised over
the batch, the commands the roll may be heading for, the maneuvers and both sides. The
margins are a few dozen tensor operations per decision whatever the grid, within 2 m
of the Rust flight. The continuation is a loop over the decisions to the capture (up to
``max_steps``), run only for the rows whose pursuit choice the margins forbid and, with
the keep rule, those where the critic overrides pursuit; on the tests' 300 states near
the walls it decides as the Rust flight does, for either aircraft.

>>> import json, torch
>>> from uavroute import _native
>>> from uavroute.rolling_shield import shielded
>>> side = json.load(open("models/f16/members/seed1.json"))
>>> core = _native.TaskCore(None, side["config"])
>>> policy = shielded(torch, torch.jit.load("models/f16/members/seed1.pt"), core, side["raw_fields"])
"""

from __future__ import annotations

import math
from typing import Any

SHIELDED_Q = -1e9
"""The Q-value a forbidden maneuver reads (the route shield's, ``agent::shield``)."""

FIELDS = ("psi_rad", "dx_north_m", "dz_east_m", "bank_rad", "roll_rate_rad_s")
"""The raw fields the lookahead reads."""

SUBSTEPS = 1
"""Trapezoid steps per wall sample."""

CONTINUATION_SAMPLE_S = 0.02
"""Time grid of the pursuit continuation, s: it flies up to ``max_steps`` decisions,
where the wall samples' grid would drift metres from the Rust flight; the cost is the
same number of tensor operations per decision."""

FIELDS_PURSUIT = ("psi_t_rad",)
"""The raw field pursuit's rule reads besides :data:`FIELDS`."""

READ_TOLERANCE = 1e-6
"""The Rust ``READ_TOLERANCE``: float32 raw fields read a rate at the limit a little below it."""


def constants(core: Any) -> dict[str, Any]:
    """Everything the graph needs from the task (``TaskCore``): the lookahead's
    assumptions and the task's geometry."""
    # The continuation's own checks (RollingShield::new): it flies calm air to a plain
    # capture disk, so a route, an approach heading or wind is refused here.
    core.pursuit_capture(0.0, 0.0, 0.0, 0.0, 0.0, 0)
    c = dict(core.rolling_lookahead())
    c.update(half=core.half, v0=core.v0, g=core.g, dt=core.dt, d_min=core.d_min,
             max_steps=core.max_steps,
             step_turns=[w * core.dt for w in core.maneuver_turn_rates()],
             continuation_sample_s=CONTINUATION_SAMPLE_S)
    return c


def build(torch: Any, inner: Any, c: dict[str, Any], raw_fields: list[str],
          pursuit_prior: float = 0.0, keep_winning_pursuit: bool = False) -> Any:
    """Two TorchScript modules: ``inner``'s Q-values of ``[B, R]`` raw rows with every
    maneuver the shield forbids at :data:`SHIELDED_Q` (and ``pursuit_prior`` added to
    pursuit's choice where it is allowed; with ``keep_winning_pursuit`` only pursuit's
    choice where the critic would override it and pursuit flown on from it by the
    centre aircraft captures), and the shield alone (each maneuver's margin, m). ``c``
    is :func:`constants`."""
    if not (math.isfinite(pursuit_prior) and pursuit_prior >= 0.0):
        raise ValueError(f"pursuit_prior = {pursuit_prior}: give a finite value >= 0")
    missing = [f for f in FIELDS + FIELDS_PURSUIT if f not in raw_fields]
    if missing:
        raise ValueError(f"the rolling wall shield reads the raw fields {', '.join(FIELDS + FIELDS_PURSUIT)}; "
                         f"this policy has no {', '.join(missing)} "
                         "(its task needs roll dynamics: scenario.roll.enabled: true)")
    class RollingWallShield(torch.nn.Module):
        """Each maneuver's margin (m) for ``[B, R]`` raw rows, ``[B, A]``."""

        def __init__(self):
            super().__init__()
            self.register_buffer("banks", torch.tensor(c["banks"], dtype=torch.float64))
            self.register_buffer("hard", torch.tensor(c["hard"], dtype=torch.float64))
            self.cols = [raw_fields.index(f) for f in FIELDS]
            self.psi_t_col = raw_fields.index("psi_t_rad")
            self.register_buffer("step_turns", torch.tensor(c["step_turns"], dtype=torch.float64))
            self.d_min = float(c["d_min"])
            self.horizon = int(c["max_steps"])
            self.fine = float(c["continuation_sample_s"])
            self.tau = float(c["tau"])
            self.rate = float(c["max_rate"])
            self.delay = float(c["delay"])
            self.centre_tau = float(c["centre_tau"])
            self.centre_rate = float(c["centre_max_rate"])
            self.centre_delay = float(c["centre_delay"])
            self.slowest = float(c["slowest_limit"])
            self.aim_tau = float(c["aim_tau"])
            self.lead_tau = float(c["lead_tau"])
            self.roll_in = float(c["roll_in_s"])
            self.sample = float(c["sample_s"])
            self.half = float(c["half"])
            self.v0 = float(c["v0"])
            self.g = float(c["g"])
            self.dt = float(c["dt"])
            self.substeps = SUBSTEPS
            self.tolerance = READ_TOLERANCE

        def bank_after(self, phi0: torch.Tensor, cmd: torch.Tensor, t: torch.Tensor,
                       tau: float, rate: float) -> torch.Tensor:
            """The roll model's closed form (``RollModel::bank_after``) for lag ``tau``
            and rate limit ``rate``."""
            e = cmd - phi0
            sign = torch.sign(e)
            cap = rate * tau
            ramp = ((e.abs() - cap) / rate).clamp(min=0.0)
            left = e.abs().clamp(max=cap)
            lin = phi0 + sign * rate * t
            decay = cmd - sign * left * torch.exp(-(t - ramp).clamp(min=0.0) / tau)
            return torch.where(t <= ramp, lin, decay)

        def phase(self, x: torch.Tensor, z: torch.Tensor, psi: torch.Tensor, phi: torch.Tensor,
                  cmd: torch.Tensor, duration: float, sample: float, tau: float,
                  rate: float) -> list[torch.Tensor]:
            """Flies states (``[..., 1]``) for ``duration`` s under ``cmd`` by the aircraft
            of lag ``tau`` and rate limit ``rate``, on a grid of ``sample`` s: the end
            state and the smallest wall clearance at the samples after the start."""
            k = max(1, int(round(duration / sample)))
            n = k * self.substeps
            h = duration / n
            t = torch.linspace(0.0, duration, n + 1, dtype=torch.float64, device=x.device)
            bank = self.bank_after(phi, cmd, t, tau, rate)
            w = -self.g * torch.tan(bank) / self.v0
            zero = torch.zeros_like(w[..., :1])
            heading = psi + torch.cat([zero, torch.cumsum(0.5 * h * (w[..., 1:] + w[..., :-1]), -1)], -1)
            vx = self.v0 * torch.cos(heading)
            vz = -self.v0 * torch.sin(heading)
            xs = x + torch.cat([zero, torch.cumsum(0.5 * h * (vx[..., 1:] + vx[..., :-1]), -1)], -1)
            zs = z + torch.cat([zero, torch.cumsum(0.5 * h * (vz[..., 1:] + vz[..., :-1]), -1)], -1)
            clear = self.half - torch.maximum(xs.abs(), zs.abs())
            worst = clear[..., self.substeps::self.substeps].amin(-1, keepdim=True)
            return [xs[..., -1:], zs[..., -1:], heading[..., -1:], bank[..., -1:], worst]

        def forward(self, raw: torch.Tensor) -> torch.Tensor:
            return self.margins_and_candidates(raw)[0]

        def margins_and_candidates(self, raw: torch.Tensor) -> list[torch.Tensor]:
            """Each maneuver's margin ``[B, A]`` (the smallest over the commands the
            roll may be heading for) and those commands, ``[B, A]`` bool."""
            r = raw.to(torch.float64)
            b = r.shape[0]
            a = self.banks.shape[0]
            # [B, pending P, maneuver M, side S, time]
            shape = [b, 1, 1, 1, 1]
            psi = r[:, self.cols[0]].reshape(shape)
            x = r[:, self.cols[1]].reshape(shape)
            z = r[:, self.cols[2]].reshape(shape)
            phi = r[:, self.cols[3]].reshape(shape)
            p = r[:, self.cols[4]].reshape(shape)
            pending = self.banks.reshape([1, a, 1, 1, 1])
            x, z, psi, phi, before = self.phase(x, z, psi, phi, pending, self.delay, self.sample,
                                                self.tau, self.rate)
            cmd = self.banks.reshape([1, 1, a, 1, 1])
            # The decision, and its command's delay into the next one.
            x, z, psi, phi, during = self.phase(x, z, psi, phi, cmd, self.dt, self.sample,
                                                self.tau, self.rate)
            hard = self.hard.reshape([1, 1, 1, -1, 1])
            x, z, psi, phi, rolling = self.phase(x, z, psi, phi, hard, self.roll_in, self.sample,
                                                 self.tau, self.rate)
            radius = self.v0 * self.v0 / (self.g * torch.tan(hard.abs()))
            side = torch.sign(hard)
            cx = x + side * radius * torch.sin(psi)
            cz = z + side * radius * torch.cos(psi)
            circle = self.half - radius - torch.maximum(cx.abs(), cz.abs())
            m = torch.minimum(torch.minimum(before, during), torch.minimum(rolling, circle))
            m = m.amax(3).reshape([b, a, a])  # the better side; [B, P, M]
            # The commands the roll may be heading for (TaskCore.commands_in_flight).
            p1 = p.reshape([b, 1])
            phi1 = r[:, self.cols[3]].reshape([b, 1])
            tol = self.tolerance
            lead = self.lead_tau * p1.abs() * (1.0 - tol) - tol
            ahead = (self.banks.reshape([1, a]) - phi1) * torch.sign(p1) >= lead
            limited = (p1.abs() >= self.slowest * (1.0 - tol)) & ahead
            aim = phi1 + self.aim_tau * p1
            off = (self.banks.reshape([1, a]) - aim).abs()
            nearest = torch.nn.functional.one_hot(off.argmin(1), a).to(torch.bool)
            cand = torch.where(limited.any(1, keepdim=True), limited, nearest)
            inf = torch.full_like(m, float("inf"))
            return [torch.where(cand.reshape([b, a, 1]), m, inf).amin(1), cand]

        def bearing(self, azimuth: torch.Tensor, psi: torch.Tensor) -> torch.Tensor:
            """``azimuth − psi`` wrapped to (−π, π], > 0 left (``observation::bearing``)."""
            return math.pi - torch.remainder(math.pi - (azimuth - psi), 2.0 * math.pi)

        def pursuit_action(self, dpsi: torch.Tensor) -> torch.Tensor:
            """Pursuit's maneuver for bearings ``dpsi`` (rad, > 0 left): the step turn
            nearest to it, the first of equals (``PursuitPolicy::action_for``)."""
            return (dpsi.unsqueeze(-1) - self.step_turns).abs().argmin(-1)

        @torch.jit.export
        def pursuit_wins(self, x: torch.Tensor, z: torch.Tensor, psi: torch.Tensor,
                         phi: torch.Tensor, pending: torch.Tensor, first: torch.Tensor,
                         centre: bool = False) -> torch.Tensor:
            """Whether maneuver ``first`` (``[N]``) flown from the states ``[N]`` with
            ``pending`` in flight, and pursuit after it, captures the target before it
            leaves the area or times out, by the slowest aircraft
            (``RollingShield::pursuit_capture``) or with ``centre`` the one at the centre
            of the ranges (``RollingShield::centre_pursuit_capture``)."""
            tau, rate, delay = self.tau, self.rate, self.delay
            if centre:
                tau, rate, delay = self.centre_tau, self.centre_rate, self.centre_delay
            # The config requires a delay in [0, dt): the Rust flight's min(delay, dt).
            x, z, psi = x.reshape([-1, 1]), z.reshape([-1, 1]), psi.reshape([-1, 1])
            phi, pending = phi.reshape([-1, 1]), pending.reshape([-1, 1])
            a = first
            won = torch.zeros(a.shape, dtype=torch.bool, device=x.device)
            done = won.clone()
            for _ in range(self.horizon):
                cmd = self.banks[a].reshape([-1, 1])
                x, z, psi, phi, _w = self.phase(x, z, psi, phi, pending, delay, self.fine, tau, rate)
                x, z, psi, phi, _w = self.phase(x, z, psi, phi, cmd, self.dt - delay, self.fine, tau, rate)
                pending = cmd
                xs, zs = x.reshape([-1]), z.reshape([-1])
                captured = (torch.hypot(xs, zs) <= self.d_min) & ~done
                left = (torch.maximum(xs.abs(), zs.abs()) > self.half) & ~done & ~captured
                won = won | captured
                done = done | captured | left
                if bool(done.all()):
                    break
                a = self.pursuit_action(self.bearing(torch.atan2(zs, -xs), psi.reshape([-1])))
            return won

        def pursuit_captures(self, r: torch.Tensor, rows: torch.Tensor, cand: torch.Tensor,
                             own: torch.Tensor, centre: bool) -> torch.Tensor:
            """Where ``rows`` (``[B]`` bool), whether pursuit flown on from its own choice
            ``own`` captures whatever command in ``cand`` is in flight (by the aircraft
            :meth:`pursuit_wins` names); ``[B]``, False outside ``rows``."""
            pairs = (rows.reshape([-1, 1]) & cand).nonzero()
            at, pend = pairs[:, 0], pairs[:, 1]
            won = self.pursuit_wins(r[at, self.cols[1]], r[at, self.cols[2]], r[at, self.cols[0]],
                                    r[at, self.cols[3]], self.banks[pend], own[at], centre)
            lost = torch.zeros(rows.shape, dtype=torch.int64, device=r.device)
            lost = lost.index_add(0, at, (~won).to(torch.int64))
            return rows & (lost == 0)

        def judge(self, raw: torch.Tensor) -> list[torch.Tensor]:
            """:meth:`allowed`, and the commands the roll may be heading for ``[B, A]``."""
            m, cand = self.margins_and_candidates(raw)
            allowed = m >= 0.0
            r = raw.to(torch.float64)
            own = self.pursuit_action(self.bearing(r[:, self.psi_t_col], r[:, self.cols[0]]))
            need = ~allowed.gather(1, own.reshape([-1, 1])).reshape([-1])
            if bool(need.any()):
                rescue = self.pursuit_captures(r, need, cand, own, False)
                allowed = allowed | (rescue.reshape([-1, 1]) & torch.nn.functional.one_hot(own, self.banks.shape[0]).to(torch.bool))
            allowed = allowed | ~allowed.any(1, keepdim=True)
            return [allowed, own, cand]

        @torch.jit.export
        def allowed(self, raw: torch.Tensor) -> list[torch.Tensor]:
            """Which maneuvers the shield allows ``[B, A]`` and pursuit's own choice
            ``[B]``: a margin ≥ 0, pursuit's choice also where pursuit flown on from it
            wins whatever command is in flight, and every maneuver where none is."""
            allowed, own, _cand = self.judge(raw)
            return [allowed, own]

    class Shielded(torch.nn.Module):
        """``inner``'s Q-values with the maneuvers the shield forbids at ``SHIELDED_Q``
        (:meth:`RollingWallShield.allowed`), and ``pursuit_prior`` added to pursuit's
        choice where it is allowed: the critic overrides pursuit only where it values
        another maneuver by more than that. With ``keep_winning_pursuit`` an override
        stands only where pursuit flown on from its own choice by the centre aircraft
        does not capture; where it does, every other maneuver reads ``SHIELDED_Q``."""

        def __init__(self, inner):
            super().__init__()
            self.inner = inner
            self.shield = RollingWallShield()
            self.forbidden = SHIELDED_Q
            self.prior = float(pursuit_prior)
            self.keep = bool(keep_winning_pursuit)

        def forward(self, raw: torch.Tensor) -> torch.Tensor:
            q = self.inner(raw)
            allowed, own, cand = self.shield.judge(raw)
            mine = torch.nn.functional.one_hot(own, q.shape[1]).to(torch.bool)
            q = torch.where(mine, q + self.prior, q)
            q = torch.where(allowed, q, torch.full_like(q, self.forbidden))
            if self.keep:
                # Only the rows where the critic overrides an allowed pursuit choice
                # fly the continuation (with the prior, a few in ten thousand).
                overrides = (q.argmax(1) != own) & allowed.gather(1, own.reshape([-1, 1])).reshape([-1])
                if bool(overrides.any()):
                    kept = self.shield.pursuit_captures(raw.to(torch.float64), overrides, cand, own, True)
                    q = torch.where(kept.reshape([-1, 1]) & ~mine, torch.full_like(q, self.forbidden), q)
            return q

    return torch.jit.script(Shielded(inner).eval()), torch.jit.script(RollingWallShield().eval())


def shielded(torch: Any, inner: Any, core: Any, raw_fields: list[str],
             pursuit_prior: float = 0.0, keep_winning_pursuit: bool = False) -> Any:
    """``inner`` (a TorchScript policy of raw rows) behind the rolling wall shield of
    the task ``core`` (``uavroute._native.TaskCore``), with ``pursuit_prior`` on
    pursuit's choice (and ``keep_winning_pursuit``, :func:`build`)."""
    return build(torch, inner, constants(core), raw_fields, pursuit_prior, keep_winning_pursuit)[0]
