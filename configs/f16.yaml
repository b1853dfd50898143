# The paper's task flown with roll dynamics fitted to the JSBSim F-16 under the project's
# autopilot (docs/jsbsim.md, scripts/fit_roll.py): the bank follows each maneuver's bank
# through a command delay, a first-order lag and a roll-rate limit, with the parameters
# drawn per episode around the fit (delay 0.27 s, tau 0.12 s, 97 deg/s) so the policy does
# not rely on one exact aircraft. The critic sees the bank and the roll rate. Every other
# key is configs/default.yaml's.
scenario:
  roll:
    enabled: true
    tau_s: [0.09, 0.16]
    max_rate_deg_s: [85.0, 110.0]
    delay_s: [0.20, 0.34]
    observed: true
