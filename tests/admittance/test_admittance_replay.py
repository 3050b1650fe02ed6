"""qm_admittance in the running stack (sim HAL, estimator, admittance, WBC mode ours; lockstep, so
the WBC paces the loop on PROXY), pushed hard enough to saturate, and a replay of its log: every PROXY tick is recomputed from the inputs PROXY itself recorded, with a
deliberately plain scalar transcription of docs/algorithm.md ("Set-valued admittance", the discrete
step) written here, independent of the C++ library."""

import math
import tomllib

import qm

from qmtools.experiments import runner
from qmtools.stack import SOURCE_DIR, Log, run_stack

CONFIG = tomllib.loads((SOURCE_DIR / "config" / "admittance.toml").read_text())
NAMES = ["Mo", "Do", "Ko", "Ms", "Ks", "Ds", "Ls"]


def gains(i):
    group = CONFIG["gains"]["trunk" if i < 6 else "arm"]
    return {n: group[n][i % 6] for n in NAMES}


def algorithm_step(state, m, i, T):
    """One tick of coordinate i, transcribed line by line from docs/algorithm.md ("Set-valued admittance")."""
    g = gains(i)
    Mo, Do, Ko, Ms, Ks, Ds, Ls = (g[n] for n in NAMES)
    p_prev, u_prev, a_prev, q_prev = state["p"], state["u"], state["a"], state["q"]
    if m.trunk_xy_on_velocity and i < 2:  # trotting: the horizontal proxies restart at the measured position
        p_prev, a_prev = q_prev, 0.0
    q, qd, tau_d, tau_f = m.q[i], m.qd[i], m.tau_d[i], m.tau_f[i]
    q0, dq0, ddq0 = m.q0[i], m.dq0[i], m.ddq0[i]
    lo, hi = m.lo[i], m.hi[i]
    # 1. free proxy step
    u_star = (Mo * u_prev + T * (tau_d - tau_f + Mo * ddq0 + Do * dq0 - Ko * (p_prev - q0))) / (Mo + T * Do + T ** 2 * Ko)
    p_star = p_prev + T * u_star
    # 2. the tracking torque is affine in the proxy position
    Khat = Ks + Ds / T + T * Ls
    S = Khat + Ms / T ** 2
    phi_b = Ds * (p_prev - q) / T + Ds * qd - Ls * a_prev
    phi_a = Ms * (q - p_prev - T * u_prev) / T ** 2
    q_star = q + (phi_b - phi_a) / S
    # 3. set-valued feedback, realized by projection
    tau_star = S * (p_star - q_star)
    tau = min(max(tau_star, lo), hi)
    p = q_star + tau / S
    u = (p - p_prev) / T
    a = a_prev + T * (p - q)
    u_dot = (u - u_prev) / T
    saturated = 1 if tau_star > hi else (-1 if tau_star < lo else 0)
    state.update(p=p, u=u, a=a, q=q)
    return {"p": p, "u": u, "u_dot": u_dot, "tau": tau, "integral": a, "saturated": saturated}


def replay(proxies, T):
    """Recomputes every PROXY tick from its recorded inputs; returns (worst difference, ticks with a
    coordinate saturated, ticks with the trunk's horizontal proxies on velocity)."""
    states = [None] * 12
    worst = 0.0
    saturated_ticks = on_velocity_ticks = 0
    for m in proxies:
        assert m.period == T
        for i in range(12):
            assert m.lo[i] <= m.tau[i] <= m.hi[i], "tick %d coordinate %d out of its bounds" % (m.seq, i)
        on_velocity_ticks += m.trunk_xy_on_velocity  # the node sets it on held ticks too
        assert m.status != m.STATUS_INVALID, "tick %d: no valid output (the WBC must not use it)" % m.seq
        if m.status == m.STATUS_HELD:
            continue  # the state did not move; nothing to recompute
        if m.status == m.STATUS_RESET:
            states = [{"p": m.q[i], "u": m.qd[i], "a": 0.0, "q": m.q[i]} for i in range(12)]
        saturated_ticks += any(m.saturated)
        for i in range(12):
            want = algorithm_step(states[i], m, i, T)
            for key in ("p", "u", "u_dot", "tau", "integral"):
                got = getattr(m, key)[i]
                err = abs(got - want[key])
                worst = max(worst, err)
                assert err <= 1e-9, "seq %d coordinate %d %s: logged %r, recomputed %r" % (m.seq, i, key, got, want[key])
            assert m.saturated[i] == want["saturated"]
    return worst, saturated_ticks, on_velocity_ticks


def test_admittance_answers_every_tick_and_replays_from_its_log(tmp_path):
    scenario = tmp_path / "push.toml"
    scenario.write_text('[[disturbance]]\nbody = "base"\nforce = [60.0, 0.0, 0.0]\nstart = 1.0\nduration = 0.5\n')
    run = run_stack("sim_wbc_ours_lockstep", tmp_path, port=7831, sim_duration=3,
                    extra_args={"hal": ["--disturbances", str(scenario)]})
    # With the estimator in the loop this push makes the robot fall at about t = 1.9 s (the
    # HAL names it, the supervisor exits 3): a control problem of its own, recorded in issue 16's
    # notes. This test is about the admittance's ticks and their replay, which hold either way.
    assert run.returncode in (0, 3), run.stderr[-3000:]
    log = Log(run.log_path)
    proxies = log.channel("PROXY")
    seqs = [m.seq for m in proxies]
    assert len(seqs) == len(set(seqs)), "a state got two PROXY answers"
    assert set(range(0, 3000)) <= set(seqs), "ticks without PROXY"
    assert proxies[0].status == proxies[0].STATUS_RESET
    worst, saturated_ticks, on_velocity_ticks = replay(proxies, CONFIG["admittance"]["period"])
    # The 60 N push on the trunk exceeds the friction bound mu fz = 27 N: the bounds were exercised.
    assert saturated_ticks > 100
    assert on_velocity_ticks == 0, "standing, the trunk's proxies hold position"
    print("replayed %d ticks, worst difference %.3g" % (len(proxies), worst))


def test_a_trot_replays_with_the_horizontal_proxies_on_velocity(tmp_path):
    # Trotting in place from 0.5 s to 2.5 s (docs/algorithm.md, "Trotting: the trunk's horizontal
    # proxies on velocity"): the flag is set on exactly the trot's ticks, and they replay too.
    scenario = {"scenario": {"description": "trot, replayed", "duration": 3.0, "modes": ["ours"],
                             "floor_friction": 1.0, "controller_mu": 0.3, "state": "estimator", "response": "trunk"},
                "command": [{"t": 0.5, "gait": "trot", "period": 0.5, "duty": 0.6}, {"t": 2.5, "gait": "stand"}]}
    r = runner.run(scenario, "ours", tmp_path, 7836)
    assert r["returncode"] == 0, r["stderr_tail"]
    log = Log(r["log"])
    proxies = log.channel("PROXY")
    trotting = {d.seq for d in log.channel("WBC_DEBUG") if d.gait == qm.operator_command_t.GAIT_TROT}
    assert trotting, "it never trotted"
    assert {m.seq for m in proxies if m.trunk_xy_on_velocity} == trotting
    worst, _, on_velocity_ticks = replay(proxies, CONFIG["admittance"]["period"])
    assert on_velocity_ticks == len(trotting)
    print("replayed %d ticks (%d trotting), worst difference %.3g" % (len(proxies), on_velocity_ticks, worst))
