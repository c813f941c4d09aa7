"""The controllers' QPs against an independent reference: the cost and constraints rebuilt here by
simulating the models step by step (no shared code with the controllers), solved by quadprog on
the unscaled problem. Also the parity of the deployed LeTac-MPC with the training layer."""

from __future__ import annotations

import numpy as np
import pytest
import quadprog

from letac.control.model_mpc import ModelMPCController, model_mpc_preset
from letac.types import GripperState, Observation, TactileFeatures, TactileFrame

from .conftest import reference_image


def _impulse_maps(step, x0: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Free response X0 (N, nx) and per-input responses G (N, nx, N) of a linear model ``step``."""

    def rollout(a: np.ndarray) -> np.ndarray:
        x, out = x0.copy(), []
        for k in range(n):
            x = step(x, a[k])
            out.append(x.copy())
        return np.array(out)

    free = rollout(np.zeros(n))
    gains = np.stack([rollout(np.eye(n)[j]) - free for j in range(n)], axis=-1)
    return free, gains


def _quadprog_box(h, g, rows, lo, hi, a_max):
    n = h.shape[0]
    c = np.vstack([np.eye(n), -np.eye(n), rows, -rows]).T
    b = np.concatenate([-a_max * np.ones(n), -a_max * np.ones(n), lo, -hi])
    keep = np.isfinite(b)
    return quadprog.solve_qp(h, -g, c[:, keep], b[keep], 0)[0]


@pytest.mark.parametrize("preset", ["paper", "authors-code"])
def test_model_mpc_qp_matches_quadprog_and_bounds(preset: str, rng: np.random.Generator) -> None:
    cfg = model_mpc_preset(preset)
    ctrl = ModelMPCController(cfg)
    dt, n = cfg.dt_s, cfg.horizon

    def step(x, a):
        c, p, v = x
        return np.array([c - cfg.k_c_px_per_mm * v * dt, p + v * dt + 0.5 * dt * dt * a, v + a * dt])

    active = 0
    for _ in range(40):
        c0, d = rng.uniform(0, 3000), rng.uniform(0, 300)
        w, v = rng.uniform(0.5, 69.5), rng.uniform(-cfg.speed_max_mm_s, cfg.speed_max_mm_s) * 0.8
        sol = ctrl.solve(c0, d, w, v)
        free, gains = _impulse_maps(step, np.array([c0, w, v]), n)
        wts = np.ones(n)
        wts[-1] = cfg.p_terminal
        target = cfg.c_ref_px + cfg.q_d * d  # e^T Q e = Q_c (c - c_ref - Q_d d)^2 + Q_v v^2
        gc, gv, gp = gains[:, 0, :], gains[:, 2, :], gains[:, 1, :]
        h = 2 * (
            cfg.q_c * gc.T @ (wts[:, None] * gc) + cfg.q_v * gv.T @ (wts[:, None] * gv) + cfg.q_a * np.eye(n)
        )
        g = 2 * (cfg.q_c * gc.T @ (wts * (free[:, 0] - target)) + cfg.q_v * gv.T @ (wts * free[:, 2]))
        rows = np.vstack([gp, gv])
        lo = np.concatenate([cfg.width_min_mm - free[:, 1], -cfg.speed_max_mm_s - free[:, 2]])
        hi = np.concatenate([cfg.width_max_mm - free[:, 1], cfg.speed_max_mm_s - free[:, 2]])
        ref = _quadprog_box(h, g, rows, lo, hi, cfg.accel_max_mm_s2)
        assert np.max(np.abs(sol.accels_mm_s2 - ref)) <= 1e-8 * max(1.0, np.max(np.abs(ref)))
        tol = 1e-9
        assert np.all(np.abs(sol.accels_mm_s2) <= cfg.accel_max_mm_s2 + tol)
        assert np.all(np.abs(sol.speeds_mm_s) <= cfg.speed_max_mm_s + tol)
        assert np.all((sol.widths_mm >= cfg.width_min_mm - tol) & (sol.widths_mm <= cfg.width_max_mm + tol))
        np.testing.assert_allclose(sol.widths_mm, free[:, 1] + gp @ ref, atol=1e-9)
        active += int(np.any(np.abs(np.abs(ref) - cfg.accel_max_mm_s2) < 1e-6))
    assert active > 5  # the bounds were really exercised


def _letac_obs(t: float, width: float, d: float, image: np.ndarray, seq: int) -> Observation:
    return Observation(
        time_s=t,
        gripper=GripperState(t, width, 0.0, 0.0),
        frame=TactileFrame(image, t, seq),
        features=TactileFeatures(0.0, d),
    )


def test_letac_qp_matches_quadprog_and_bounds(rng: np.random.Generator) -> None:
    from letac.control.letac_mpc import LeTacMPCController
    from letac.control.mpc_problem import embedding_weight_matrix
    from letac.control.standin import standin_model

    ref_img = reference_image()
    model = standin_model(ref_img)
    ctrl = LeTacMPCController(model)
    box, layer = ctrl.config.deployed, model.layer_config
    dt, n = layer.dt_s, layer.horizon
    q_f = embedding_weight_matrix(model.l_f, layer.eps)
    ctrl.reset(GripperState(0.0, 40.0, 0.0, 0.0), seed=0)
    active = 0
    for k in range(60):
        img = np.clip(ref_img.astype(int) - rng.integers(0, 60), 0, 255).astype(np.uint8)
        width, d = rng.uniform(1.0, 69.0), rng.uniform(0, 300)
        v0 = ctrl._planned_speed_mm_s
        ctrl.step(_letac_obs(k / 25, width, d, img, k))
        sol = ctrl.last_solution
        f0 = model.encoder.encode(img)

        def step(x, a):
            # x = [f (M), p, v]: f_{k+1} = f_k + A_f v_k, gripper double integrator
            f, p, v = x[:-2], x[-2], x[-1]
            return np.concatenate([f + model.a_f * v, [p + v * dt + 0.5 * dt * dt * a, v + a * dt]])

        x0 = np.concatenate([f0, [width, v0]])
        free, gains = _impulse_maps(step, x0, n)
        wts = np.ones(n)
        wts[-1] = layer.p_terminal
        qv, qa, v_ref = box.k_v * layer.q_v, box.k_a * layer.q_a, box.k_d * d
        # cost over k = n+1..n+N; f_k at step k uses v up to k-1 (the rollout's k-th state)
        h = 2 * qa * np.eye(n)
        g = np.zeros(n)
        for i in range(n):
            gf, gv = gains[i, :-2, :], gains[i, -1, :]
            h += 2 * wts[i] * (gf.T @ q_f @ gf + qv * np.outer(gv, gv))
            g += 2 * wts[i] * (gf.T @ q_f @ free[i, :-2] + qv * gv * (free[i, -1] - v_ref))
        gp, gvv = gains[:, -2, :], gains[:, -1, :]
        rows = np.vstack([gp, gvv])
        lo = np.concatenate([box.width_min_mm - free[:, -2], -box.speed_max_mm_s - free[:, -1]])
        hi = np.concatenate([box.width_max_mm - free[:, -2], box.speed_max_mm_s - free[:, -1]])
        if sol.relaxed:
            continue
        ref = _quadprog_box(h, g, rows, lo, hi, box.accel_max_mm_s2)
        assert sol.status == "optimal"
        assert np.max(np.abs(sol.accels_mm_s2 - ref)) <= 1e-8 * max(1.0, np.max(np.abs(ref)))
        tol = 1e-9
        assert np.all(np.abs(sol.accels_mm_s2) <= box.accel_max_mm_s2 + tol)
        assert np.all(np.abs(sol.speeds_mm_s) <= box.speed_max_mm_s + tol)
        assert np.all((sol.widths_mm >= box.width_min_mm - tol) & (sol.widths_mm <= box.width_max_mm + tol))
        active += int(np.any(np.abs(np.abs(ref) - box.accel_max_mm_s2) < 1e-6))
    assert active > 5


def test_parity_with_training_layer_when_constraints_inactive() -> None:
    """K_v = K_a = 1, K_d = 0 and limits far away: the controller's plan is the layer's."""
    from letac.control.letac_mpc import LeTacMPCConfig, LeTacMPCController
    from letac.control.mpc_problem import DeployedMPCConfig, solve_layer
    from letac.control.standin import StandInConfig, standin_model

    ref_img = reference_image()
    model = standin_model(ref_img, StandInConfig(projection_weight=1.0, seed=4))
    wide = DeployedMPCConfig(
        k_v=1.0,
        k_a=1.0,
        k_d=0.0,
        width_min_mm=-1e6,
        width_max_mm=1e6,
        speed_max_mm_s=1e6,
        accel_max_mm_s2=1e9,
    )
    ctrl = LeTacMPCController(model, LeTacMPCConfig(deployed=wide))
    width = 35.0
    ctrl.reset(GripperState(0.0, width, 0.0, 0.0), seed=0)
    rng = np.random.default_rng(7)
    for k in range(20):
        img = np.clip(ref_img.astype(int) + rng.integers(-40, 40, size=ref_img.shape), 0, 255).astype(
            np.uint8
        )
        v0 = ctrl._planned_speed_mm_s
        cmd = ctrl.step(_letac_obs(k / 25, width, 50.0, img, k))
        sol = ctrl.last_solution
        layer_widths = solve_layer(
            model.layer_config, model.a_f, model.l_f, model.encoder.encode(img), width, v0
        )
        np.testing.assert_allclose(sol.widths_mm, layer_widths, rtol=0, atol=1e-8)
        assert cmd.width_mm == pytest.approx(layer_widths[0], abs=1e-8)
        width = cmd.width_mm
