import gymnasium as gym
import numpy as np
import pytest

from exarl.policies import ActionHead, make_policy


@pytest.mark.parametrize("kind,hidden", [("linear", []), ("mlp", [8, 5]), ("lstm", [6, 4])])
def test_batched_forward_equals_one_by_one(kind, hidden):
    policy = make_policy(kind, obs_dim=3, out_dim=2, hidden=hidden)
    rng = np.random.default_rng(0)
    params = rng.normal(size=(4, policy.n_params))
    obs = rng.normal(size=(5, 4, 3))  # 5 steps, 4 candidates
    batched = policy.bind(params)
    singles = [policy.bind(params[i:i + 1]) for i in range(4)]
    for t in range(5):
        out = batched(obs[t])
        assert out.shape == (4, 2)
        for i in range(4):
            np.testing.assert_allclose(out[i], singles[i](obs[t, i:i + 1])[0], rtol=1e-12)


def test_parameter_count():
    assert make_policy("linear", 3, 2, bias=False).n_params == 6
    assert make_policy("mlp", 3, 1, [16]).n_params == 3 * 16 + 16 + 16 + 1
    assert make_policy("lstm", 3, 1, [4]).n_params == 16 * 3 + 16 * 4 + 16 + 4 + 1


def test_lstm_state_is_reset_per_rollout():
    policy = make_policy("lstm", 2, 1, [5])
    net = policy.bind(np.random.default_rng(3).normal(size=(1, policy.n_params)))
    seq = np.random.default_rng(4).normal(size=(6, 1, 2))
    first = [net(o).copy() for o in seq]
    continued = [net(o).copy() for o in seq]  # state carried over: differs
    net.reset()
    again = [net(o).copy() for o in seq]
    np.testing.assert_array_equal(np.array(first), np.array(again))
    assert not np.allclose(np.array(first), np.array(continued))


def test_box_actions_squashed_into_bounds():
    head = ActionHead(gym.spaces.Box(np.array([-2.0, 0.0], np.float32), np.array([2.0, 1.0], np.float32)))
    act = head(np.array([[100.0, -100.0], [0.0, 0.0]]))
    assert act.dtype == np.float32
    np.testing.assert_allclose(act, [[2.0, 0.0], [0.0, 0.5]], atol=1e-6)


def test_discrete_actions_by_argmax():
    head = ActionHead(gym.spaces.Discrete(3))
    np.testing.assert_array_equal(head(np.array([[0.1, 0.9, 0.0], [2.0, 1.0, 0.0]])), [1, 0])
    assert head.out_dim == 3


def test_wrong_parameter_size_is_an_error():
    policy = make_policy("mlp", 3, 1, [4])
    with pytest.raises(ValueError, match="parameters"):
        policy.bind(np.zeros((1, policy.n_params + 1)))
