"""A minimum-effort lift of the default box by two Pandas, solved by iLQR on the simulator's
step Jacobians and replayed on the simulator (docs/derivatives.md §10).

The problem: the two Pandas of the default scenario (examples/lift.toml) hold its 2 kg box and
lift it by 0.2 m in 1.5 s, with the box's orientation kept and everything at rest at the end,
at the least effort

    J = Σ_k (u_kᵀ u_k + ½ w_q̇ ‖q̇_k‖² + ½ w_b b(x_k)) · dt
        + ½ w_p ‖p_K − p_goal‖² + ½ w_r ‖log(R_K R_goalᵀ)‖² + ½ w_v ‖q̇_K‖²

over the K = 1.5 s / dt steps of the simulator (its RK4 step, its projections; dt = 5 ms, so that
the whole solve takes well under a minute),
u_k the joint torques held over step k, each within ``LIMIT_FRACTION`` of its effort limit;
(p, R) the box's pose, from arm 1's kinematics of the closed chain; q̇_K the joint velocities
at the end (the box's twist and the arms' self-motion at rest). The regularisation: a small
running cost on the joint velocities (w_q̇) and b(x), the squares of how far each joint goes
past ``POSITION_MARGIN`` inside its position limits or past ``VELOCITY_FRACTION`` of its
velocity limit (zero inside), so that the solution keeps to the joints' limits.

The solver: iLQR (Gauss–Newton DDP) with the torque bounds of box-constrained iLQR (each
backward step's quadratic program solved by projected Newton, the gains of the clamped
torques set to zero), a Levenberg–Marquardt term ``mu`` on Q_uu and a backtracking line search
on the rolled-out cost. Each rollout is the simulator itself, driven by ``TorqueReplay`` with
the policy u = ū_k + α k_k + K_k (x − x̄_k); each linearisation is one
``Simulation.step_derivatives_batch`` call along the rolled-out trajectory. It starts from the
default minimum-jerk lift under the decoupled controller (the same 0.2 m in 1.5 s, no turn), and
the effort of the solution is reported against that lift's (the same measure, Σ τᵀτ·dt of the
recorded applied torques over the K steps).

Run it: ``python examples/ilqr_lift.py`` (about 15 s on two cores).
"""

from __future__ import annotations

import pathlib
import tempfile
from dataclasses import dataclass

import numpy as np

import chaindyn

HERE = pathlib.Path(__file__).resolve().parent
DURATION = 1.5  # s
DT = 0.005  # s, the simulator's step for both runs (the default scenario's is 1 ms)
HEIGHT = 0.2  # m, straight up
W_POS = 1e6  # terminal weights: position (1/m²), orientation (1/rad²), joint velocity (s²/rad²)
W_ROT = 1e5
W_VEL = 1e3
LIMIT_FRACTION = 0.95  # the torque bounds, as a fraction of each joint's effort limit
W_QD = 1.0  # running cost on the joint velocities (N²·m²·s²/rad²)
W_BOUND = 1e4  # running cost past the margins inside the position and velocity limits
POSITION_MARGIN = 0.05  # rad
VELOCITY_FRACTION = 0.8
MAX_ITERATIONS = 40
TOLERANCE = 1e-6  # stop when an iteration lowers the cost by less than this fraction
ALPHAS = (1.0, 0.5, 0.25, 0.1, 0.03)


def lift_scenario(text: str | None = None) -> str:
    """The default scenario's text made the task's: 1.5 s, a straight 0.2 m lift, steps of DT."""
    text = (HERE / "lift.toml").read_text() if text is None else text
    for old, new in (("duration = 4.0", f"duration = {DURATION}"),
                     ("dt = 0.001", f"dt = {DT}"),
                     ("rotation = [0.0, 0.0, 30.0]", "rotation = [0.0, 0.0, 0.0]"),
                     ("duration = 2.0", f"duration = {DURATION}")):
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    return text


def decoupled_lift():
    """The default minimum-jerk lift under the decoupled controller, every step recorded:
    (the simulation at its start, its record)."""
    with tempfile.TemporaryDirectory() as d:
        path = pathlib.Path(d) / "lift.toml"
        path.write_text(lift_scenario())
        loaded, duration = chaindyn.load_scenario(path)
    sim = chaindyn.Simulation(loaded.plant, loaded.controller, dt=loaded.dt, q0=loaded.q)
    start = chaindyn.Simulation(loaded.plant, loaded.controller, dt=loaded.dt, q0=loaded.q)
    return start, sim.run(duration)


def effort(rec, steps: int, dt: float) -> float:
    """Σ τᵀτ·dt of the recorded applied torques over the first ``steps`` steps."""
    tau = rec.tau[:steps]
    return float(dt * np.sum(tau * tau))


def log3(R: np.ndarray) -> np.ndarray:
    """The rotation vector of R (angle < π)."""
    c = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    theta = np.arccos(c)
    w = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return w if theta < 1e-9 else w * theta / np.sin(theta)


def box_qp(H, g, lo, hi, x0, iterations=50):
    """min ½ xᵀHx + gᵀx over lo ≤ x ≤ hi by projected Newton (H positive definite):
    (x, the mask of the free entries)."""
    x = np.clip(x0, lo, hi)
    for _ in range(iterations):
        grad = g + H @ x
        free = ~(((x <= lo) & (grad > 0)) | ((x >= hi) & (grad < 0)))
        if not free.any():
            break
        step = np.zeros_like(x)
        step[free] = -np.linalg.solve(H[np.ix_(free, free)], grad[free])
        f0 = 0.5 * x @ H @ x + g @ x
        a = 1.0
        while True:
            xn = np.clip(x + a * step, lo, hi)
            if 0.5 * xn @ H @ xn + g @ xn - f0 <= 0.1 * grad @ (xn - x) or a < 1e-8:
                break
            a *= 0.5
        done = np.max(np.abs(xn - x)) <= 1e-13 * (1.0 + np.max(np.abs(x)))
        x = xn
        if done:
            break
    grad = g + H @ x
    return x, ~(((x <= lo) & (grad > 0)) | ((x >= hi) & (grad < 0)))


@dataclass
class Result:
    """What ``solve`` found: the policy (torques ``u`` (K, N12), gains (K, N12, 2·N12),
    states ``x`` (K + 1, 2·N12)), the internal wrench ``eps`` (K + 1, 6) the plant realised
    along it (its last rollout's), the cost before and after each accepted iteration, the
    gradient ``‖Q_u‖`` over the torques not held at a bound, at the last iteration's
    linearisation relative to the first's, and the goal."""

    u: np.ndarray
    gains: np.ndarray
    x: np.ndarray
    eps: np.ndarray
    costs: list
    gradient: float
    iterations: int
    goal: np.ndarray
    bounds: np.ndarray
    dt: float


class Lift:
    """The problem on the simulation ``sim`` (its plant, dt, integrator and start state)."""

    def __init__(self, sim: chaindyn.Simulation):
        self.sim = sim
        self.plant = sim.plant
        self.dt = sim.dt
        self.steps = int(round(DURATION / self.dt))
        self.n = self.plant.dof
        self.q0, self.qd0 = sim.q.copy(), sim.qd.copy()
        pose = self.plant.terms(self.q0, self.qd0).object_pose
        self.goal = pose.copy()
        self.goal[2, 3] += HEIGHT
        arm = chaindyn.models.panda()
        effort_limits, velocity_limits = (np.array(v * 2) for v in _urdf_limits(arm))
        self.bounds = LIMIT_FRACTION * effort_limits
        lower, upper = arm.joint_limits
        self.q_lo = np.r_[lower, lower] + POSITION_MARGIN
        self.q_hi = np.r_[upper, upper] - POSITION_MARGIN
        self.v_max = VELOCITY_FRACTION * velocity_limits

    def _excess(self, x):
        """Each joint's excess past its position margin and its velocity fraction (signed,
        zero inside)."""
        q, qd = x[..., :self.n], x[..., self.n:]
        eq = np.minimum(q - self.q_lo, 0.0) + np.maximum(q - self.q_hi, 0.0)
        ev = np.minimum(qd + self.v_max, 0.0) + np.maximum(qd - self.v_max, 0.0)
        return eq, ev

    def running(self, x):
        """The running state cost of each state of x (…, 2·N12), per second."""
        eq, ev = self._excess(x)
        qd = x[..., self.n:]
        return 0.5 * W_QD * np.sum(qd * qd, -1) + 0.5 * W_BOUND * (np.sum(eq * eq, -1) + np.sum(ev * ev, -1))

    def running_derivatives(self, x):
        """Its gradient and (diagonal) Hessian at one state, times dt."""
        n, dt = self.n, self.dt
        eq, ev = self._excess(x)
        g = dt * np.r_[W_BOUND * eq, W_QD * x[n:] + W_BOUND * ev]
        h = dt * np.r_[W_BOUND * (eq != 0), W_QD + W_BOUND * (ev != 0)]
        return g, h

    def terminal(self, x: np.ndarray) -> float:
        q, qd = x[:self.n], x[self.n:]
        pose = self.plant.terms(q, qd).object_pose
        ep = pose[:3, 3] - self.goal[:3, 3]
        er = log3(pose[:3, :3] @ self.goal[:3, :3].T)
        return 0.5 * W_POS * ep @ ep + 0.5 * W_ROT * er @ er + 0.5 * W_VEL * qd @ qd

    def terminal_derivatives(self, x: np.ndarray):
        """The terminal cost's gradient (central differences, h = 1e-6) and its Gauss–Newton
        Hessian (from the box's Jacobian through arm 1, J'₁)."""
        n = self.n
        g = np.zeros(2 * n)
        for i in range(2 * n):
            h = 1e-6 * max(1.0, abs(x[i]))
            e = np.zeros(2 * n)
            e[i] = h
            g[i] = (self.terminal(x + e) - self.terminal(x - e)) / (2 * h)
        jp = self.plant.terms(x[:n], x[n:]).J_prime[0]
        J = np.zeros((6, n))
        J[:, :jp.shape[1]] = jp
        H = np.zeros((2 * n, 2 * n))
        H[:n, :n] = W_POS * J[:3].T @ J[:3] + W_ROT * J[3:].T @ J[3:]
        H[n:, n:] = W_VEL * np.eye(n)
        return g, H

    def cost(self, x: np.ndarray, u: np.ndarray) -> float:
        return float(self.dt * (np.sum(u * u) + np.sum(self.running(x[:-1]))) + self.terminal(x[-1]))

    def replay(self, u, gains=None, x=None, eps=None) -> chaindyn.TorqueReplay:
        """The policy as a TorqueReplay of K + 1 rows (the last, for the final state, holds
        the last torque without feedback), reporting ``eps`` (K + 1, 6) as its ε_d if given."""
        u1 = np.vstack([u, u[-1:]])
        if gains is None:
            return chaindyn.TorqueReplay(u1, self.dt, eps_ref=eps)
        g1 = np.concatenate([gains, np.zeros((1,) + gains.shape[1:])])
        return chaindyn.TorqueReplay(u1, self.dt, g1, x, eps_ref=eps)

    def rollout(self, u, gains=None, x=None, eps=None, **options):
        """The simulator driven by the policy: (states (K + 1, 2·N12), the torques commanded
        (K, N12), the record)."""
        sim = chaindyn.Simulation(self.plant, self.replay(u, gains, x, eps), dt=self.dt, q0=self.q0, qd0=self.qd0, **options)
        rec = sim.run(self.steps * self.dt)
        xs = np.hstack([rec.q, rec.qd])
        us = u.copy()
        if gains is not None:
            us += np.einsum("kij,kj->ki", gains, xs[:-1] - x[:-1])
        return xs, us, rec


def _urdf_limits(arm: chaindyn.Arm):
    """Each joint's effort and velocity limits, read from the Panda's URDF."""
    import xml.etree.ElementTree as ET
    root = ET.fromstring(chaindyn.models.urdf("panda"))
    limits = {j.get("name"): j.find("limit") for j in root.iter("joint") if j.find("limit") is not None}
    return ([float(limits[name].get(key)) for name in arm.joint_names] for key in ("effort", "velocity"))


def solve(lift: Lift, x_init: np.ndarray, u_init: np.ndarray, eps_init: np.ndarray, verbose: bool = False) -> Result:
    """iLQR from the trajectory (x_init, u_init) (a feasible lift, with its internal wrench
    eps_init)."""
    K, n, dt = lift.steps, lift.n, lift.dt
    lo, hi = -lift.bounds, lift.bounds
    x, u, eps = x_init, np.clip(u_init, lo, hi), eps_init
    J = lift.cost(x, u)
    costs, mu = [J], 0.0
    k_prev = np.zeros((K, n))
    grad0 = None
    gradient = np.inf
    it = 0
    for it in range(1, MAX_ITERATIONS + 1):
        d = lift.sim.step_derivatives_batch(u, x[:-1, :n], x[:-1, n:])
        fx, fu = d["dx_dx"], d["dx_du"]
        Vx, Vxx = lift.terminal_derivatives(x[-1])
        kff = np.zeros((K, n))
        gains = np.zeros((K, n, 2 * n))
        dv1 = dv2 = 0.0
        qu_norm = 0.0
        for k in range(K - 1, -1, -1):
            A, B = fx[k], fu[k]
            lx, lxx = lift.running_derivatives(x[k])
            Qu = 2 * dt * u[k] + B.T @ Vx
            Qx = lx + A.T @ Vx
            VB = Vxx @ B
            Quu = 2 * dt * np.eye(n) + B.T @ VB
            Qux = VB.T @ A
            Qxx = np.diag(lxx) + A.T @ Vxx @ A
            Hreg = Quu + mu * np.eye(n)
            kk, free = box_qp(Hreg, Qu, lo - u[k], hi - u[k], k_prev[k])
            qu_norm += Qu[free] @ Qu[free]  # the gradient on the torques not held at a bound
            KK = np.zeros((n, 2 * n))
            if free.any():
                KK[free] = -np.linalg.solve(Hreg[np.ix_(free, free)], Qux[free])
            kff[k], gains[k] = kk, KK
            Vx = Qx + KK.T @ Quu @ kk + KK.T @ Qu + Qux.T @ kk
            Vxx = Qxx + KK.T @ Quu @ KK + KK.T @ Qux + Qux.T @ KK
            Vxx = 0.5 * (Vxx + Vxx.T)
            dv1 += kk @ Qu
            dv2 += 0.5 * kk @ Quu @ kk
        gradient = np.sqrt(qu_norm)
        grad0 = gradient if grad0 is None else grad0
        k_prev = kff
        accepted = False
        for alpha in ALPHAS:
            xn, un, rec = lift.rollout(u + alpha * kff, gains, x)
            Jn = lift.cost(xn, un)
            expected = -(alpha * dv1 + alpha * alpha * dv2)
            if expected > 0 and J - Jn > 0.1 * expected:
                accepted = True
                break
        if verbose:
            print(f"iteration {it}: cost {J:.6g} -> {Jn:.6g}, alpha {alpha}, mu {mu:.1e}, |Q_u| {gradient:.3e}, "
                  f"expected decrease {expected:.3e}", flush=True)
        if not accepted:
            mu = max(10.0 * mu, 1e-3)
            if mu > 1e3:
                break
            continue
        mu = mu / 10.0 if mu > 1e-3 else 0.0
        decrease = (J - Jn) / J
        x, u, J, eps = xn, un, Jn, rec.eps
        costs.append(J)
        if decrease < TOLERANCE:
            break
    return Result(u=u, gains=gains, x=x, eps=eps, costs=costs, gradient=gradient / grad0, iterations=it,
                  goal=lift.goal, bounds=lift.bounds, dt=dt)


def main(verbose: bool = True):
    start, reference = decoupled_lift()
    lift = Lift(start)
    K, n = lift.steps, lift.n
    x0 = np.hstack([reference.q, reference.qd])
    u0 = reference.tau[:K]  # applied torques (the commands less the joint damping): a start
    result = solve(lift, x0, u0, reference.eps, verbose=verbose)
    # The replay: the policy, reporting the plan's internal wrench as its ε_d.
    xs, _, rec = lift.rollout(result.u, result.gains, result.x, result.eps)
    return lift, reference, result, rec


if __name__ == "__main__":
    lift, reference, result, rec = main()
    K, dt = lift.steps, lift.dt
    final = rec.object_pose[-1]
    print(f"iterations {result.iterations}, cost {result.costs[0]:.6g} -> {result.costs[-1]:.6g}, "
          f"|Q_u| {result.gradient:.2e} of the first")
    angle = np.degrees(np.linalg.norm(log3(final[:3, :3] @ result.goal[:3, :3].T)))
    print(f"final box error {np.linalg.norm(final[:3, 3] - result.goal[:3, 3]):.2e} m, {angle:.2e} deg, "
          f"speed {np.linalg.norm(rec.object_twist[-1][:3]):.2e} m/s")
    print(f"effort: iLQR {effort(rec, K, dt):.6g}, decoupled minimum-jerk lift {effort(reference, K, dt):.6g} (N²·m²·s)")
    print(chaindyn.format_summary(rec.summary()))
