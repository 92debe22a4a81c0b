"""ShieldWrapper on a cheap environment: the env checker passes; shielded runs never collide."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from shield.envs.integrators import SingleIntegratorObstacles
from shield.runtime.core import Shield
from shield.runtime.monitors import BarrierMonitor
from shield.runtime.wrapper import ShieldWrapper
from verifiers import ControlAffineSystem, FilterConfig, HighOrderCBF, SafetyFilter


def make_shield(env: SingleIntegratorObstacles, style: str = "hybrid") -> Shield:
    import casadi as ca

    x = ca.SX.sym("x", 2)
    system = ControlAffineSystem.from_casadi(x, ca.SX.zeros(2, 1), ca.SX.eye(2), "integrator")
    barriers = [
        HighOrderCBF(
            system,
            lambda s, o=o: (s[0] - o.x) ** 2 + (s[1] - o.y) ** 2 - o.radius**2,
            1.0,
            name=f"obstacle_{i}",
        )
        for i, o in enumerate(env.obstacles)
    ]
    low, high = env.action_space.low, env.action_space.high
    monitor = BarrierMonitor(
        SafetyFilter(system, barriers, FilterConfig(n_inputs=2, lower=low, upper=high))
    )
    return Shield([monitor], lambda state: np.zeros(2), low, high, style=style)


def run(env: gym.Env, episodes: int, seed: int) -> tuple[int, list[dict]]:
    rng = np.random.default_rng(seed)
    collisions, infos = 0, []
    for episode in range(episodes):
        env.reset(seed=seed + episode)
        for _ in range(120):
            action = np.clip(np.array([1.0, 0.0]) + rng.normal(scale=0.3, size=2), -1, 1)
            _, _, terminated, truncated, info = env.step(action)
            infos.append(info)
            collisions += info["collision"]
            if terminated or truncated:
                break
    return collisions, infos


def test_the_wrapped_env_passes_gymnasiums_checker():
    env = SingleIntegratorObstacles()
    wrapped = ShieldWrapper(env, make_shield(env))
    with pytest.warns(UserWarning, match="different from the unwrapped"):  # it is a wrapper
        check_env(wrapped, skip_render_check=True)


@pytest.mark.parametrize("style", ["filter", "hybrid"])
def test_shielded_runs_never_collide_while_raw_runs_do(style):
    raw_collisions, _ = run(SingleIntegratorObstacles(), 6, seed=1)
    env = SingleIntegratorObstacles()
    shielded_collisions, infos = run(ShieldWrapper(env, make_shield(env, style)), 6, seed=1)
    assert raw_collisions > 0
    assert shielded_collisions == 0
    assert any(info["shield"].intervened for info in infos)
    assert all(info["shield"].fault == "" for info in infos)


def test_intervention_penalty_lowers_the_reward_of_corrected_steps():
    env = SingleIntegratorObstacles()
    wrapped = ShieldWrapper(env, make_shield(env), intervention_penalty=0.5)
    plain = ShieldWrapper(SingleIntegratorObstacles(), make_shield(env))
    wrapped.reset(seed=3)
    plain.reset(seed=3)
    for _ in range(40):
        _, r1, *_, info = wrapped.step(np.array([1.0, 0.0]))
        _, r2, *_ = plain.step(np.array([1.0, 0.0]))
        assert r1 == pytest.approx(r2 - (0.5 if info["shield"].intervened else 0.0))


def test_a_discrete_action_space_is_refused_with_a_reason():
    env = SingleIntegratorObstacles()
    shield = make_shield(env)
    with pytest.raises(TypeError, match="Box action spaces"):
        ShieldWrapper(gym.make("CartPole-v1"), shield)


@pytest.mark.parametrize("vector", ["sync", "async"])
def test_the_wrapper_works_inside_vector_envs(vector):
    def make():
        env = SingleIntegratorObstacles()
        return ShieldWrapper(env, make_shield(env))

    cls = gym.vector.SyncVectorEnv if vector == "sync" else gym.vector.AsyncVectorEnv
    envs = cls([make, make])
    try:
        envs.reset(seed=0)
        collisions = 0
        for _ in range(60):
            _, _, _, _, info = envs.step(np.tile([1.0, 0.0], (2, 1)))
            collisions += int(np.sum(info["collision"]))
            assert len(info["shield"]) == 2
        assert collisions == 0
    finally:
        envs.close()
