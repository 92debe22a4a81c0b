"""The learned meta-controller: its file is refused when tampered or malformed, its NumPy
inference is the training network's, the shield never executes an action the monitors reject
whatever the switching policy decides (random, always the AC, the shipped network), the rule's
decisions are those of the checked path, and training is deterministic for a seed."""

from __future__ import annotations

import itertools

import gymnasium as gym
import highway_env  # noqa: F401 - registers the environments
import numpy as np
import pytest
import torch
from _highway_scenes import scenes
from hypothesis import given
from hypothesis import strategies as st

from shield.envs.integrators import SingleIntegratorObstacles
from shield.highway.meta_controller import DEFAULT_MODEL, INPUTS, load_meta_controller
from shield.highway.meta_env import MetaControlEnv
from shield.highway.meta_training import TrainConfig, q_module, to_network, train
from shield.highway.presets import build_highway
from shield.presets.registry import make_preset
from shield.runtime.core import Shield
from shield.runtime.learned_switching import (
    Choice,
    ChoiceSwitching,
    LearnedMetaController,
    QNetwork,
    SwitchingInputs,
    load_network,
    save_network,
)
from shield.runtime.meta_controller import MetaController, Mode, SwitchDecision, SwitchingConfig

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def env() -> gym.Env:
    return gym.make("highway-fast-v0")


@pytest.fixture(scope="module")
def shields(env):
    """``(style, slot) -> `` a ``highway-learned`` shield, built once (the examples reset it)."""
    built = {}

    def shield(style: str, slot: int = 0):
        if (style, slot) not in built:
            built[style, slot] = build_highway(env, "highway-learned", style)[0]
        return built[style, slot]

    return shield


def small_network(seed: int = 0) -> QNetwork:
    rng = np.random.default_rng(seed)
    sizes = (INPUTS.size, 8, 3)
    return QNetwork(
        tuple(rng.normal(size=(a, b)) for a, b in itertools.pairwise(sizes)),
        tuple(rng.normal(size=b) for b in sizes[1:]),
    )


# The file.


def test_a_saved_network_loads_back_the_same(tmp_path):
    path = save_network(tmp_path / "mc.npz", small_network(), INPUTS)
    network, inputs = load_network(path)
    x = np.random.default_rng(1).normal(size=(5, INPUTS.size))
    np.testing.assert_array_equal(network(x), small_network()(x))
    assert inputs.margin_names == INPUTS.margin_names


def test_the_shipped_file_is_small_and_loads():
    assert DEFAULT_MODEL.stat().st_size < 2_000_000
    assert load_meta_controller().inputs.margin_names == INPUTS.margin_names


def _rewrite(path, **changes):
    """The file at ``path`` with some entries changed (the digest kept as it was)."""
    with np.load(path) as file:
        arrays = {name: file[name] for name in file.files}
    arrays.update(changes)
    arrays = {name: value for name, value in arrays.items() if value is not None}
    np.savez(path, **arrays)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (dict(weight_0=np.zeros((INPUTS.size, 8))), "digest"),
        (dict(margin_clip=np.array(5.0)), "digest"),
        (dict(bias_1=None), "missing"),
        (dict(extra=np.zeros(2)), "unexpected"),
        (dict(format=np.array("something else")), "not a"),
        (dict(weight_0=np.array([None, 1], dtype=object)), "pickled"),
    ],
)
def test_a_tampered_or_malformed_file_is_refused(tmp_path, change, message):
    path = save_network(tmp_path / "mc.npz", small_network(), INPUTS)
    _rewrite(path, **change)
    with pytest.raises(ValueError, match=message):
        load_network(path)


def test_files_that_are_not_networks_are_refused(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_network(tmp_path / "absent.npz")
    (tmp_path / "text.npz").write_text("not a zip")
    with pytest.raises(ValueError, match="not a meta-controller file"):
        load_network(tmp_path / "text.npz")
    (tmp_path / "big.npz").write_bytes(b"0" * 2_000_001)
    with pytest.raises(ValueError, match="2 MB"):
        load_network(tmp_path / "big.npz")


@pytest.mark.parametrize(
    ("weights", "biases", "message"),
    [
        ((np.zeros((4, 3)),), (np.zeros(2),), "do not fit"),
        ((np.zeros((4, 5)), np.zeros((4, 3))), (np.zeros(5), np.zeros(3)), "takes 4 inputs"),
        ((np.zeros((4, 2)),), (np.zeros(2),), "one per choice"),
        ((np.full((4, 3), np.nan),), (np.zeros(3),), "NaN"),
        ((np.zeros((4, 3)),), (), "one bias per layer"),
    ],
)
def test_bad_networks_are_refused(weights, biases, message):
    with pytest.raises(ValueError, match=message):
        QNetwork(weights, biases)


def test_a_layout_that_does_not_fit_the_network_or_the_shield_is_refused():
    with pytest.raises(ValueError, match="takes 30 inputs"):
        LearnedMetaController(small_network(), SwitchingInputs(np.ones(3), ("a",), 1.0), abs)
    with pytest.raises(ValueError, match="distinct"):
        SwitchingInputs(np.ones(3), ("a", "a"), 1.0)
    with pytest.raises(ValueError, match="margins"):
        INPUTS.vector(np.zeros(25), {"other": 1.0}, Mode.AC)


# Inference.


def test_numpy_inference_is_the_training_networks():
    torch.manual_seed(0)
    module = q_module(INPUTS.size, (16, 16))
    x = np.random.default_rng(0).normal(size=(64, INPUTS.size))
    with torch.no_grad():
        expected = module(torch.as_tensor(x)).numpy()
    np.testing.assert_allclose(to_network(module)(x), expected, rtol=1e-12, atol=1e-12)


def test_a_failing_feature_function_sends_the_step_to_the_sc():
    def broken(state):
        raise RuntimeError("no scene")

    controller = LearnedMetaController(small_network(), INPUTS, broken)
    controller.observe(np.zeros(3))
    decision = controller.decide(dict.fromkeys(INPUTS.margin_names, 1.0))
    assert decision.mode is Mode.SC and "no scene" in decision.reason


# The hard rule: nothing the monitors reject is executed.


class Scripted(ChoiceSwitching):
    """A switching policy that plays a drawn sequence of choices (observing the state)."""

    def __init__(self, choices):
        super().__init__()
        self.choices, self.step = list(choices), 0

    def choose(self, margins):
        self.step += 1
        return Choice(self.choices[(self.step - 1) % len(self.choices)])


class AlwaysAC:
    """Hands every step to the AC, whatever the margins."""

    def reset(self):
        pass

    def decide(self, margins, correction_exists=True, fault=False):
        return SwitchDecision(Mode.AC, None, "", 0, 0.0)


def _assert_only_accepted_actions_run(shield, steps):
    """Each executed action has every monitor margin >= 0, or is the SC's while it drives."""
    controller = shield.safety_controller
    for scene, proposal in steps:
        decision = shield.step(scene, proposal)
        executed = int(decision.executed)
        margins = shield.candidate_margins(scene)[shield.index_of(decision.executed)]
        assert (margins >= 0).all() or (
            decision.mode is Mode.SC and executed == controller(scene)
        ), (decision.mode, executed, margins, decision.reason)
        if decision.mode is Mode.AC:
            assert (margins >= 0).all()


@pytest.fixture(scope="module")
def shipped() -> LearnedMetaController:
    return load_meta_controller()


@pytest.mark.parametrize("style", ["switch", "hybrid"])
@pytest.mark.parametrize("policy", ["scripted", "always-ac", "shipped"])
@given(
    steps=st.lists(st.tuples(scenes(), st.integers(0, 4)), min_size=1, max_size=4), data=st.data()
)
def test_no_switching_policy_executes_an_action_the_monitors_reject(
    shields, shipped, style, policy, steps, data
):
    shield = shields(style)
    if policy == "scripted":
        shield.switching = Scripted(data.draw(st.lists(st.sampled_from(Choice), min_size=1)))
    elif policy == "always-ac":
        shield.switching = AlwaysAC()
    else:
        shield.switching = shipped
    shield.reset()
    _assert_only_accepted_actions_run(shield, steps)


@given(
    state=st.tuples(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0)),
    proposal=st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
)
def test_a_box_shield_in_switch_style_never_executes_a_rejected_proposal(state, proposal):
    monitors = make_preset(SingleIntegratorObstacles())[0].monitors
    shield = Shield(
        monitors, lambda s: np.zeros(2), -np.ones(2), np.ones(2), "switch", switching=AlwaysAC()
    )
    decision = shield.step(np.array(state), np.array(proposal))
    if decision.mode is Mode.AC:
        assert min(decision.executed_margins.values()) >= 0
    else:
        np.testing.assert_array_equal(decision.executed, np.zeros(2))


class CheckedRule(MetaController):
    """The rule, taken through the shield's checked path (it is not the MetaController type)."""


@pytest.mark.parametrize("style", ["switch", "hybrid"])
@given(scene_list=st.lists(scenes(), min_size=1, max_size=5), data=st.data())
def test_the_rules_decisions_are_those_of_the_checked_path(shields, style, scene_list, data):
    fast, checked = shields(style, 0), shields(style, 1)
    fast.switching = MetaController(SwitchingConfig(0.0, 0.5, 2))  # the preset's rule
    checked.switching = CheckedRule(SwitchingConfig(0.0, 0.5, 2))
    for scene in scene_list:
        proposal = data.draw(st.integers(0, 4))
        a, b = fast.step(scene, proposal), checked.step(scene, proposal)
        assert (a.mode, a.event, a.reason, int(a.executed)) == (
            b.mode,
            b.event,
            b.reason,
            int(b.executed),
        )


# Plugging it in.


def test_the_preset_and_make_preset_take_the_learned_meta_controller(env, shipped):
    shield, _ = make_preset(env, "highway-learned-mc", style="switch")
    assert isinstance(shield.switching, LearnedMetaController)
    shield, _ = make_preset(env, "highway-learned", style="switch", switching=shipped)
    assert shield.switching is shipped
    with pytest.raises(ValueError, match="filter"):
        make_preset(env, "highway-learned", style="filter", switching=shipped)
    with pytest.raises(TypeError, match="switching policy"):
        make_preset(env, "highway-learned", style="switch", switching=object())


# Training.


class CountingEnv(gym.Env):
    """A fast stand-in for MetaControlEnv: the reward favours the choice matching a drawn bit."""

    def __init__(self):
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (4,))
        self.action_space = gym.spaces.Discrete(3)
        self._rng, self._t = np.random.default_rng(0), 0

    def _x(self):
        return self._rng.uniform(-1.0, 1.0, 4)

    def reset(self, *, seed=None, options=None):
        self._rng, self._t = np.random.default_rng(seed), 0
        self._now = self._x()
        return self._now, {}

    def step(self, action):
        reward = float(action == (self._now[0] > 0))
        self._t += 1
        self._now = self._x()
        return self._now, reward, False, self._t >= 10, {"crashed": False}


def test_training_is_deterministic_for_a_seed():
    config = TrainConfig(steps=300, learning_starts=50, batch_size=16, target_sync=40, hidden=(8,))
    first, stats = train(config, env=CountingEnv())
    second, _ = train(config, env=CountingEnv())
    for a, b in zip(first.weights + first.biases, second.weights + second.biases, strict=True):
        np.testing.assert_array_equal(a, b)
    assert len(stats.returns) == 30
    other, _ = train(TrainConfig(**{**config.__dict__, "seed": 1}), env=CountingEnv())
    assert not np.array_equal(other.weights[0], first.weights[0])


def test_the_training_environment_labels_its_transitions():
    env = MetaControlEnv(policies=("aggressive",))
    x, _ = env.reset(seed=0)
    assert x.shape == (INPUTS.size,) and np.isfinite(x).all()
    for choice in (Choice.KEEP, Choice.FSC, Choice.KEEP, Choice.RSC):
        x, reward, *_ = env.step(choice)
        assert np.isfinite(reward) and x.shape == (INPUTS.size,)
    assert env.switching.mode is Mode.AC  # the last choice returned control to the AC
    env.close()
