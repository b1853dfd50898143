"""The rolling wall shield inside an exported policy's graph (needs torch).

A policy trained with roll dynamics flies on an aircraft whose first turn begins only
after the command delay and the roll-in, so near a wall the turn it chooses can bulge
out of the area. The shield lets the policy choose only among the maneuvers after
which a hard turn's circle, rolled into, still fits inside the walls, when any does
(the route shield's rule, docs/missions.md, for an aircraft that rolls). The lookahead
is the Rust ``sim::rolling_walls`` (``TaskCore.rolling_wall_margins``); this module
restates it as tensor ops so that the policy file carries it: every consumer of the
TorchScript policy (``uavroute eval``, the Python envs, the JSBSim check) flies the
shielded policy. ``scripts/tests/test_rolling_shield.py`` checks it against the Rust
lookahead.

The lookahead flies the slowest aircraft the config's roll ranges allow: exact for it,
pessimistic for a faster one but not a bound (docs/jsbsim.md). The flight is integrated
on a time grid (the trapezoid rule every ``sample_s``) with the roll model's closed-form
bank, vectorised over the batch, the commands the roll may be heading for, the
maneuvers and both sides: a few dozen tensor operations per decision whatever the grid,
within 2 m of the Rust flight.

>>> import json, torch
>>> from uavroute import _native
>>> from uavroute.rolling_shield import shielded
>>> side = json.load(open("models/f16/members/seed1.json"))
>>> core = _native.TaskCore(None, side["config"])
>>> policy = shielded(torch, torch.jit.load("models/f16/members/seed1.pt"), core, side["raw_fields"])
"""

from __future__ import annotations

from typing import Any

SHIELDED_Q = -1e9
"""The Q-value a forbidden maneuver reads (the route shield's, ``agent::shield``)."""

FIELDS = ("psi_rad", "dx_north_m", "dz_east_m", "bank_rad", "roll_rate_rad_s")
"""The raw fields the lookahead reads."""

SUBSTEPS = 1
"""Trapezoid steps per wall sample."""

READ_TOLERANCE = 1e-6
"""The Rust ``READ_TOLERANCE``: float32 raw fields read a rate at the limit a little below it."""


def constants(core: Any) -> dict[str, Any]:
    """Everything the graph needs from the task (``TaskCore``): the lookahead's
    assumptions and the task's geometry."""
    c = dict(core.rolling_lookahead())
    c.update(half=core.half, v0=core.v0, g=core.g, dt=core.dt)
    return c


def build(torch: Any, inner: Any, c: dict[str, Any], raw_fields: list[str]) -> Any:
    """Two TorchScript modules: ``inner``'s Q-values of ``[B, R]`` raw rows with every
    maneuver the shield forbids at :data:`SHIELDED_Q`, and the shield alone (each
    maneuver's margin, m). ``c`` is :func:`constants`."""
    missing = [f for f in FIELDS if f not in raw_fields]
    if missing:
        raise ValueError(f"the rolling wall shield reads the raw fields {', '.join(FIELDS)}; "
                         f"this policy has no {', '.join(missing)} "
                         "(its task needs roll dynamics: scenario.roll.enabled: true)")
    class RollingWallShield(torch.nn.Module):
        """Each maneuver's margin (m) for ``[B, R]`` raw rows, ``[B, A]``."""

        def __init__(self):
            super().__init__()
            self.register_buffer("banks", torch.tensor(c["banks"], dtype=torch.float64))
            self.register_buffer("hard", torch.tensor(c["hard"], dtype=torch.float64))
            self.cols = [raw_fields.index(f) for f in FIELDS]
            self.tau = float(c["tau"])
            self.rate = float(c["max_rate"])
            self.delay = float(c["delay"])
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

        def bank_after(self, phi0: torch.Tensor, cmd: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
            """The roll model's closed form (``RollModel::bank_after``)."""
            e = cmd - phi0
            sign = torch.sign(e)
            cap = self.rate * self.tau
            ramp = ((e.abs() - cap) / self.rate).clamp(min=0.0)
            left = e.abs().clamp(max=cap)
            lin = phi0 + sign * self.rate * t
            decay = cmd - sign * left * torch.exp(-(t - ramp).clamp(min=0.0) / self.tau)
            return torch.where(t <= ramp, lin, decay)

        def phase(self, x: torch.Tensor, z: torch.Tensor, psi: torch.Tensor, phi: torch.Tensor,
                  cmd: torch.Tensor, duration: float) -> list[torch.Tensor]:
            """Flies states (``[..., 1]``) for ``duration`` s under ``cmd``: the end
            state and the smallest wall clearance at the samples after the start."""
            k = max(1, int(round(duration / self.sample)))
            n = k * self.substeps
            h = duration / n
            t = torch.linspace(0.0, duration, n + 1, dtype=torch.float64, device=x.device)
            bank = self.bank_after(phi, cmd, t)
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
            x, z, psi, phi, before = self.phase(x, z, psi, phi, pending, self.delay)
            cmd = self.banks.reshape([1, 1, a, 1, 1])
            # The decision, and its command's delay into the next one.
            x, z, psi, phi, during = self.phase(x, z, psi, phi, cmd, self.dt)
            hard = self.hard.reshape([1, 1, 1, -1, 1])
            x, z, psi, phi, rolling = self.phase(x, z, psi, phi, hard, self.roll_in)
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
            return torch.where(cand.reshape([b, a, 1]), m, inf).amin(1)

    class Shielded(torch.nn.Module):
        """``inner``'s Q-values with the maneuvers the shield forbids at ``SHIELDED_Q``:
        those with a negative margin, none where every margin is negative (the slowest
        aircraft of the ranges could not turn away there; the one flown may)."""

        def __init__(self, inner):
            super().__init__()
            self.inner = inner
            self.shield = RollingWallShield()
            self.forbidden = SHIELDED_Q

        def forward(self, raw: torch.Tensor) -> torch.Tensor:
            q = self.inner(raw)
            allowed = self.shield(raw) >= 0.0
            allowed = allowed | ~allowed.any(1, keepdim=True)
            return torch.where(allowed, q, torch.full_like(q, self.forbidden))

    return torch.jit.script(Shielded(inner).eval()), torch.jit.script(RollingWallShield().eval())


def shielded(torch: Any, inner: Any, core: Any, raw_fields: list[str]) -> Any:
    """``inner`` (a TorchScript policy of raw rows) behind the rolling wall shield of
    the task ``core`` (``uavroute._native.TaskCore``)."""
    return build(torch, inner, constants(core), raw_fields)[0]
