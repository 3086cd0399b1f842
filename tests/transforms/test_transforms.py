"""PreferenceReward and StateEntropyReward, checked along torchrl's transform test contract.

Each transform is exercised with no env, in ``Compose``, on an env (single and ``SerialEnv``),
on a replay buffer, with nested keys, and through its inverse where it has one; the uses it
does not support raise errors that name the problem.
"""
from __future__ import annotations

import logging

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.data import LazyMemmapStorage, LazyTensorStorage, ListStorage, ReplayBuffer, TensorDictReplayBuffer
from torchrl.envs import Compose, GymEnv, RenameTransform, SerialEnv, TransformedEnv
from torchrl.envs.utils import check_env_specs

from pref_torchrl.reward import RewardEnsemble
from pref_torchrl.transforms import PreferenceReward, StateEntropyReward

OBS, ACT = 3, 1


def _ens(seed: int = 0, obs_dim: int = OBS, act_dim: int = ACT, **kw) -> RewardEnsemble:
    return RewardEnsemble(obs_dim, act_dim, num_members=3, num_cells=[16], seed=seed, **kw)


def _steps(n: int, seed: int = 0, obs_dim: int = OBS, act_dim: int = ACT) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    return TensorDict(
        {
            "observation": torch.randn(n, obs_dim, generator=g),
            "action": torch.randn(n, act_dim, generator=g),
            "next": {"observation": torch.randn(n, obs_dim, generator=g),
                     "reward": torch.randn(n, 1, generator=g)},
        },
        [n],
    )


def _expected(ens: RewardEnsemble, obs: torch.Tensor, act: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Reference labels: a plain call of the ensemble on the same (obs, action)."""
    with torch.no_grad():
        r = ens.member_rewards(TensorDict({"observation": obs, "action": act}, obs.shape[:-1]))
    return r.mean(0).unsqueeze(-1), r.std(0).unsqueeze(-1)


def _check_labels(ens, td, obs_key="observation", act_key="action",
                  out=(("next", "pref_reward"), ("next", "pref_reward_std"))):
    mean, std = _expected(ens, td.get(obs_key), td.get(act_key))
    torch.testing.assert_close(td.get(out[0]), mean)
    torch.testing.assert_close(td.get(out[1]), std)
    assert td.get(out[0]).dtype == torch.float32 and td.get(out[0]).shape == (*td.batch_size, 1)


# =========================================================================== PreferenceReward
class TestPreferenceReward:
    def test_no_env(self):
        ens = _ens()
        t = PreferenceReward(ens)
        td = _steps(10)
        out = t(td.clone())
        _check_labels(ens, out)
        # Time-batched data [B, H] keeps its shape: [B, H, 1].
        seg = _steps(12).reshape(3, 4)
        _check_labels(ens, t(seg.clone()))
        assert not out["next", "pref_reward"].requires_grad

    def test_chunked_equals_unchunked(self):
        ens = _ens()
        td = _steps(37)
        a = PreferenceReward(ens, chunk_size=5)(td.clone())
        b = PreferenceReward(ens)(td.clone())
        torch.testing.assert_close(a["next", "pref_reward"], b["next", "pref_reward"])
        torch.testing.assert_close(a["next", "pref_reward_std"], b["next", "pref_reward_std"])

    def test_compose(self):
        ens = _ens()
        t = Compose(PreferenceReward(ens), StateEntropyReward(k=2, normalize=False))
        out = t(_steps(12))
        _check_labels(ens, out)
        assert out["next", "intrinsic_reward"].shape == (12, 1)

    def test_discrete_index_actions(self):
        ens = _ens(obs_dim=4, act_dim=0, num_actions=2)
        td = TensorDict({"observation": torch.randn(6, 4), "action": torch.tensor([0, 1, 1, 0, 1, 0])}, [6])
        out = PreferenceReward(ens)(td)
        one_hot = torch.nn.functional.one_hot(td["action"], 2)
        mean, _ = _expected(ens, td["observation"], one_hot)
        torch.testing.assert_close(out["next", "pref_reward"], mean)

    # ---------------------------------------------------------------- replay buffer
    @pytest.mark.parametrize("storage_cls", [LazyTensorStorage, LazyMemmapStorage])
    def test_replay_buffer_lazy(self, storage_cls, tmp_path):
        ens = _ens()
        kw = {"scratch_dir": tmp_path} if storage_cls is LazyMemmapStorage else {}
        rb = TensorDictReplayBuffer(storage=storage_cls(30, **kw), batch_size=8, transform=PreferenceReward(ens))
        data = _steps(20)
        rb.extend(data)
        assert ("next", "pref_reward") not in rb.storage[:].keys(True)  # inv passes data through
        batch = rb.sample()  # grad mode on purpose: SAC samples with grad enabled
        _check_labels(ens, batch)
        assert not batch["next", "pref_reward"].requires_grad
        _check_labels(ens, rb[3:9])
        _check_labels(ens, rb[:])

    def test_sampling_never_writes_into_storage(self):
        """rb[:] hands the transform views of storage: labels must not leak into it."""
        ens = _ens()
        t = PreferenceReward(ens)
        data = t.add_placeholder(_steps(15))  # a stored column the transform will relabel
        rb = TensorDictReplayBuffer(storage=LazyTensorStorage(15), batch_size=5, transform=t)
        rb.extend(data)
        before = rb.storage[:].clone()
        full = rb[:]
        _check_labels(ens, full)
        rb.sample()
        rb[2:7]
        after = rb.storage[:]
        assert (after == before).all()
        assert (after["next", "pref_reward"] == 0).all()

    def test_ensemble_is_outside_module_registry(self, tmp_path):
        ens = _ens()
        ens.train()
        t = PreferenceReward(ens)
        rb = TensorDictReplayBuffer(storage=LazyTensorStorage(10), transform=t)
        assert not t.training  # the buffer called .eval() on its transform ...
        assert ens.training  # ... which did not reach the ensemble
        assert t.ensemble is ens
        assert list(t.children()) == [] and t.state_dict() == {}
        rb.extend(_steps(5))
        rb.dumps(tmp_path / "rb")
        assert not (tmp_path / "rb" / "transform.t").exists()  # no ensemble weights in the dump
        clone = t.clone()
        assert clone.ensemble is ens
        other = _ens(seed=3)
        t.set_ensemble(other)
        assert t.ensemble is other
        _check_labels(other, rb.sample(4))
        with pytest.raises(TypeError, match="features"):
            t.set_ensemble(torch.nn.Linear(2, 2))

    def test_eager_inverse_labels_at_extend_and_leaves_input_alone(self):
        ens = _ens()
        t = PreferenceReward(ens, mode="eager")
        rb = TensorDictReplayBuffer(storage=LazyTensorStorage(20), batch_size=6, transform=t)
        data = _steps(12)
        rb.extend(data)
        assert ("next", "pref_reward") not in data.keys(True)  # the caller's data is untouched
        _check_labels(ens, rb.storage[:])
        t.set_ensemble(_ens(seed=5))
        stale = rb.sample()
        _check_labels(ens, stale)  # eager: sample returns what is stored, i.e. the old labels

    @pytest.mark.parametrize("storage_cls", [LazyTensorStorage, LazyMemmapStorage])
    @pytest.mark.parametrize("chunk", [None, 3])
    def test_relabel_after_wraparound(self, storage_cls, chunk, tmp_path):
        ens = _ens()
        kw = {"scratch_dir": tmp_path} if storage_cls is LazyMemmapStorage else {}
        t = PreferenceReward(ens, mode="eager")
        rb = TensorDictReplayBuffer(storage=storage_cls(10, **kw), batch_size=4, transform=t)
        for seed in range(3):  # 24 transitions into 10 slots: the ring wraps twice
            rb.extend(_steps(8, seed=seed))
        assert len(rb) == 10
        new = _ens(seed=7)
        t.set_ensemble(new)
        assert t.relabel(rb, chunk_size=chunk) == 10
        stored = rb.storage[:]
        _check_labels(new, stored)
        # physical ring order: slots 6-9 and 0-3 hold the last extend, 4-5 the second's tail;
        # the inputs of the transitions are untouched, only the two columns change
        last, middle = _steps(8, seed=2)["observation"], _steps(8, seed=1)["observation"]
        torch.testing.assert_close(stored["observation"], torch.cat([last[4:], middle[6:], last[:4]]))

    def test_relabel_storage_directly_partial_and_empty(self):
        ens = _ens()
        t = PreferenceReward(ens, mode="eager")
        rb = TensorDictReplayBuffer(storage=LazyTensorStorage(50), transform=t)
        assert t.relabel(rb) == 0  # nothing stored yet
        rb.extend(_steps(7))
        t.set_ensemble(_ens(seed=2))
        assert t.relabel(rb.storage, chunk_size=2) == 7  # a Storage works too; only len rows
        _check_labels(t.ensemble, rb.storage[:])

    def test_relabel_two_dim_storage(self):
        ens = _ens()
        t = PreferenceReward(ens)
        storage = LazyTensorStorage(6, ndim=2)
        rb = TensorDictReplayBuffer(storage=storage, transform=PreferenceReward(ens, mode="eager"))
        rb.extend(_steps(8).reshape(2, 4))  # [N_envs, T]
        t.set_ensemble(_ens(seed=4))
        assert t.relabel(storage, chunk_size=3) == len(storage) == storage[:].numel()
        _check_labels(t.ensemble, storage[:])

    def test_relabel_errors(self):
        ens = _ens()
        lazy = PreferenceReward(ens)
        rb = TensorDictReplayBuffer(storage=LazyTensorStorage(10), transform=lazy)
        rb.extend(_steps(4))
        with pytest.raises(KeyError, match="mode='eager'"):
            lazy.relabel(rb)  # lazy buffers keep no column
        with pytest.raises(TypeError, match="tensor storage"):
            plain = ReplayBuffer(storage=ListStorage(10))
            plain.extend([torch.zeros(3)])
            lazy.relabel(plain)
        with pytest.raises(TypeError, match="ReplayBuffer or Storage"):
            lazy.relabel(object())
        with pytest.raises(ValueError, match="chunk_size"):
            lazy.relabel(rb, chunk_size=0)
        eager = PreferenceReward(ens, mode="eager")
        raw = TensorDictReplayBuffer(storage=LazyTensorStorage(10))
        raw.extend(_steps(4))
        raw.append_transform(eager)
        with pytest.raises(KeyError, match="pref_reward"):
            raw.sample(2)  # eager sampling of data that never passed through extend

    def test_nested_keys_buffer_and_relabel(self):
        ens = _ens()
        in_keys, out_keys = (("agent", "obs"), "action"), (("next", "agent", "r"), "r_std")
        t = PreferenceReward(ens, in_keys=in_keys, out_keys=out_keys, mode="eager")
        data = _steps(9)
        data["agent", "obs"] = data.pop("observation")
        rb = TensorDictReplayBuffer(storage=LazyTensorStorage(5), batch_size=4, transform=t)
        rb.extend(data)
        t.set_ensemble(_ens(seed=1))
        assert t.relabel(rb) == 5
        _check_labels(t.ensemble, rb.storage[:], obs_key=("agent", "obs"), out=out_keys)
        lazy = PreferenceReward(t.ensemble, in_keys=in_keys, out_keys=out_keys)
        _check_labels(t.ensemble, lazy(data.clone()), obs_key=("agent", "obs"), out=out_keys)

    # ---------------------------------------------------------------- env
    def test_env_single(self):
        ens = _ens()
        env = TransformedEnv(GymEnv("Pendulum-v1"), PreferenceReward(ens))
        check_env_specs(env)
        assert "pref_reward" in env.full_reward_spec.keys() and "pref_reward_std" in env.full_reward_spec.keys()
        roll = env.rollout(6)
        _check_labels(ens, roll)  # r(s_t, a_t): root observation and action of each step
        assert "pref_reward" not in roll.keys()  # nothing at the root / at reset

    def test_env_serial_both_ways(self):
        ens = _ens()
        outer = TransformedEnv(SerialEnv(2, lambda: GymEnv("Pendulum-v1")), PreferenceReward(ens))
        check_env_specs(outer)
        _check_labels(ens, outer.rollout(3))
        inner = SerialEnv(2, lambda: TransformedEnv(GymEnv("Pendulum-v1"), PreferenceReward(ens)))
        check_env_specs(inner)
        roll = inner.rollout(3)
        assert roll["next", "pref_reward"].shape == (2, 3, 1)
        _check_labels(ens, roll)
        inner.close()
        outer.close()

    def test_env_discrete_cartpole_one_hot(self):
        ens = _ens(obs_dim=4, act_dim=0, num_actions=2)
        env = TransformedEnv(GymEnv("CartPole-v1"), PreferenceReward(ens))
        check_env_specs(env)
        roll = env.rollout(5)
        assert roll["action"].shape == (5, 2)  # one-hot
        _check_labels(ens, roll)

    def test_env_nested_keys_and_collector(self):
        ens = _ens()
        out_keys = (("next", "pref", "mean"), ("next", "pref", "std"))
        env = TransformedEnv(
            GymEnv("Pendulum-v1"),
            Compose(RenameTransform(["observation"], [("agent", "obs")]),
                    PreferenceReward(ens, in_keys=(("agent", "obs"), "action"), out_keys=out_keys)),
        )
        check_env_specs(env)
        collector = Collector(env, policy=None, frames_per_batch=10, total_frames=10)
        data = next(iter(collector))
        collector.shutdown()
        _check_labels(ens, data, obs_key=("agent", "obs"), out=out_keys)

    def test_env_errors(self):
        with pytest.raises(ValueError, match="observation_dim=3"):
            TransformedEnv(GymEnv("CartPole-v1"), PreferenceReward(_ens())).rollout(2)
        with pytest.raises(KeyError, match="'obs'"):
            TransformedEnv(GymEnv("Pendulum-v1"), PreferenceReward(_ens(), in_keys=("obs", "action"))).rollout(2)
        with pytest.raises(ValueError, match="under 'next'"):
            env = TransformedEnv(GymEnv("Pendulum-v1"), PreferenceReward(_ens(), out_keys=("r", "r_std")))
            env.rollout(2)
        with pytest.raises(RuntimeError, match="step t"):
            PreferenceReward(_ens())._call(TensorDict())

    def test_bad_arguments_and_missing_keys(self):
        ens = _ens()
        with pytest.raises(KeyError, match="'observation'"):
            PreferenceReward(ens)(TensorDict({"action": torch.zeros(2, 1)}, [2]))
        with pytest.raises(KeyError, match="in_key.*agent.*obs"):
            PreferenceReward(ens, in_keys=(("agent", "obs"), "action"))(_steps(2))
        with pytest.raises(ValueError, match="observation_dim"):
            PreferenceReward(ens)(_steps(2, obs_dim=5))
        with pytest.raises(ValueError, match="mode"):
            PreferenceReward(ens, mode="sometimes")
        with pytest.raises(ValueError, match="in_keys"):
            PreferenceReward(ens, in_keys=("observation",))
        with pytest.raises(ValueError, match="out_keys"):
            PreferenceReward(ens, out_keys=("a", "a"))
        with pytest.raises(ValueError, match="chunk_size"):
            PreferenceReward(ens, chunk_size=0)


# =========================================================================== StateEntropyReward
def _brute_kth(queries: np.ndarray, ref: np.ndarray, k: int, exclude_diag: bool = False,
               skip_one_zero: bool = False) -> np.ndarray:
    """Exact k-th neighbour distance by sorting the full distance matrix (float64 numpy)."""
    d = np.sqrt(((queries[:, None, :] - ref[None, :, :]) ** 2).sum(-1))
    if exclude_diag:
        np.fill_diagonal(d, np.inf)
    d.sort(axis=1)
    if skip_one_zero:
        return np.where(d[:, 0] == 0, d[:, k], d[:, k - 1])
    return d[:, k - 1]


def _obs_td(x: torch.Tensor) -> TensorDict:
    return TensorDict({"next": {"observation": x}}, x.shape[:-1])


class TestStateEntropyReward:
    @pytest.mark.parametrize("k", [1, 3, 5])
    def test_batch_reference_matches_brute_force(self, k):
        x = torch.randn(40, 4, generator=torch.Generator().manual_seed(k))
        out = StateEntropyReward(k=k, normalize=False)(_obs_td(x))["next", "intrinsic_reward"]
        expected = np.log(1e-6 + _brute_kth(x.double().numpy(), x.double().numpy(), k, exclude_diag=True))
        assert out.shape == (40, 1) and out.dtype == torch.float32
        np.testing.assert_allclose(out.squeeze(-1).numpy(), expected, rtol=1e-5, atol=1e-6)

    def test_chunked_equals_unchunked(self):
        x = torch.randn(53, 3)
        a = StateEntropyReward(k=4, chunk_size=7, normalize=False)(_obs_td(x))["next", "intrinsic_reward"]
        b = StateEntropyReward(k=4, chunk_size=4096, normalize=False)(_obs_td(x))["next", "intrinsic_reward"]
        torch.testing.assert_close(a, b, rtol=0, atol=1e-7)

    def test_batch_reference_excludes_self(self):
        x = torch.tensor([[0.0], [1.0], [3.0], [3.0]])
        out = StateEntropyReward(k=1, normalize=False, eps=1e-6)(_obs_td(x))["next", "intrinsic_reward"]
        # nearest *other* point: 1, 1, and the duplicate at distance 0 for the last two
        expected = torch.log(1e-6 + torch.tensor([[1.0], [1.0], [0.0], [0.0]]))
        torch.testing.assert_close(out, expected)

    def test_batch_shape_and_multiple_in_keys(self):
        a, b = torch.randn(3, 5, 2), torch.randn(3, 5, 1)
        td = TensorDict({"next": {"pos": a, "vel": b}}, [3, 5])
        t = StateEntropyReward(k=2, in_keys=(("next", "pos"), ("next", "vel")), normalize=False)
        out = t(td)["next", "intrinsic_reward"]
        assert out.shape == (3, 5, 1)
        flat = torch.cat([a, b], -1).reshape(15, 3).double().numpy()
        np.testing.assert_allclose(out.reshape(-1).numpy(), np.log(1e-6 + _brute_kth(flat, flat, 2, True)),
                                   rtol=1e-5, atol=1e-6)

    def test_storage_reference_matches_brute_force_and_respects_len(self):
        g = torch.Generator().manual_seed(0)
        stored = torch.randn(30, 3, generator=g) + 5.0  # far from 0: unused (zero) rows would be near
        rb = TensorDictReplayBuffer(storage=LazyTensorStorage(100))
        rb.extend(_obs_td(stored))
        t = StateEntropyReward(k=3, reference="storage", reference_buffer=rb, reference_size=1000,
                               normalize=False)
        queries = torch.cat([stored[:6], torch.zeros(4, 3)])  # six stored states, four new ones
        out = t(_obs_td(queries))["next", "intrinsic_reward"].squeeze(-1)
        expected = _brute_kth(queries.double().numpy(), stored.double().numpy(), 3, skip_one_zero=True)
        np.testing.assert_allclose(out.numpy(), np.log(1e-6 + expected), rtol=1e-5, atol=1e-6)

    def test_storage_reference_subsample_and_wraparound(self):
        rb = TensorDictReplayBuffer(storage=LazyMemmapStorage(40))
        for seed in range(3):  # wraps: only the last 40 of 60 states remain
            rb.extend(_obs_td(torch.randn(20, 2, generator=torch.Generator().manual_seed(seed))))
        stored = rb.storage[:]["next", "observation"].clone()
        queries = torch.randn(8, 2)
        full = StateEntropyReward(k=2, reference="storage", reference_buffer=rb, normalize=False)
        sub = StateEntropyReward(k=2, reference="storage", reference_buffer=rb.storage, reference_size=10,
                                 normalize=False)
        d_full = full(_obs_td(queries))["next", "intrinsic_reward"].squeeze(-1)
        d_sub = sub(_obs_td(queries))["next", "intrinsic_reward"].squeeze(-1)
        expected = np.log(1e-6 + _brute_kth(queries.double().numpy(), stored.double().numpy(), 2, skip_one_zero=True))
        np.testing.assert_allclose(d_full.numpy(), expected, rtol=1e-5, atol=1e-6)
        assert (d_sub >= d_full - 1e-5).all()  # a subset's k-th neighbour is never nearer

    def test_replay_buffer_storage_unchanged_and_no_grad(self):
        rb = TensorDictReplayBuffer(storage=LazyTensorStorage(30), batch_size=10,
                                    transform=StateEntropyReward(k=3))
        data = _obs_td(torch.randn(30, 3))
        data["next", "intrinsic_reward"] = torch.zeros(30, 1)
        rb.extend(data)
        before = rb.storage[:].clone()
        full = rb[:]
        assert not (full["next", "intrinsic_reward"] == 0).all()
        rb.sample()
        assert (rb.storage[:] == before).all()
        assert not full["next", "intrinsic_reward"].requires_grad

    def test_normalisation_and_running_stats(self):
        x1, x2 = torch.randn(25, 3), torch.randn(30, 3)
        raw = StateEntropyReward(k=3, normalize=False)
        r1 = raw(_obs_td(x1))["next", "intrinsic_reward"].double()
        r2 = raw(_obs_td(x2))["next", "intrinsic_reward"].double()
        t = StateEntropyReward(k=3, update_stats=True)
        out1 = t(_obs_td(x1))["next", "intrinsic_reward"]
        assert int(t.count) == 25
        torch.testing.assert_close(t.running_var, r1.var(correction=0))
        torch.testing.assert_close(out1, (r1 / r1.std(correction=0)).float())  # std only, no centring
        t(_obs_td(x2))
        both = torch.cat([r1, r2])
        torch.testing.assert_close(t.running_mean, both.mean())
        torch.testing.assert_close(t.running_var, both.var(correction=0))
        # state_dict carries the statistics (torchrl's RunningMeanStd buffers; so does rb.dumps)
        sd = t.state_dict()
        assert set(sd) == {"running_stats.count", "running_stats.mean", "running_stats.var"}
        assert all(v.dtype == torch.float64 for v in sd.values())
        fresh = StateEntropyReward(k=3)
        fresh.load_state_dict(sd)
        torch.testing.assert_close(fresh.running_std, t.running_std)
        assert float(fresh.count) == 55.0
        t.reset_statistics()
        assert int(t.count) == 0 and float(t.running_std) == 1.0

    def test_running_stats_are_torchrl_running_mean_std_with_exact_first_batch(self):
        from torchrl.envs.transforms import RunningMeanStd

        t = StateEntropyReward(k=2)
        assert isinstance(t.running_stats, RunningMeanStd)
        assert float(t.count) == 0.0 and float(t.running_var) == 1.0  # no pseudo-count (epsilon=0)
        g = torch.Generator().manual_seed(0)
        batches = [torch.randn(n, generator=g, dtype=torch.float64) * 0.3 + 1.5 for n in (7, 1, 40, 3)]
        t.update_statistics(batches[0])
        # exactly the first batch's moments: the initial var of 1 has no weight
        torch.testing.assert_close(t.running_var, batches[0].float().double().var(correction=0))
        for b in batches[1:]:
            t.update_statistics(b)
        t.update_statistics(torch.empty(0))  # an empty batch changes nothing (no 0 / 0)
        both = torch.cat(batches)
        assert float(t.count) == both.numel() == 51
        # RunningMeanStd takes each batch's moments in float32: within float32 rounding of the exact values
        torch.testing.assert_close(t.running_mean, both.mean(), rtol=1e-6, atol=1e-7)
        torch.testing.assert_close(t.running_var, both.var(correction=0), rtol=1e-5, atol=1e-7)
        torch.testing.assert_close(t.running_std, both.std(correction=0), rtol=1e-5, atol=1e-7)

    def test_std_is_one_until_min_count_values(self):
        t = StateEntropyReward(k=2, min_count=10)
        t.update_statistics(torch.tensor([0.0, 4.0] * 4, dtype=torch.float64))  # 8 values, var 4
        assert float(t.count) == 8 and float(t.running_std) == 1.0
        t.update_statistics(torch.tensor([0.0, 4.0], dtype=torch.float64))  # 10 values: the std applies
        assert float(t.running_std) == pytest.approx(2.0)

    def test_stats_follow_training_flag_unless_forced(self):
        x = torch.randn(20, 3)
        t = StateEntropyReward(k=2)  # update_stats=None: follows .training
        t.eval()
        t(_obs_td(x))
        assert int(t.count) == 0
        t.train()
        t(_obs_td(x))
        assert int(t.count) == 20
        # a replay buffer puts its transform in eval mode: stats are frozen ...
        rb = TensorDictReplayBuffer(storage=LazyTensorStorage(20), batch_size=10, transform=t)
        rb.extend(_obs_td(x))
        rb.sample()
        assert int(t.count) == 20
        # ... until the trainer asks for updates explicitly
        t.update_stats = True
        rb.sample()
        assert int(t.count) == 30
        t.update_stats = False
        t.train()
        t(_obs_td(x))
        assert int(t.count) == 30
        t.update_statistics(torch.ones(5))
        assert int(t.count) == 35

    def test_dumps_keeps_stats(self, tmp_path):
        t = StateEntropyReward(k=2, update_stats=True)
        rb = TensorDictReplayBuffer(storage=LazyTensorStorage(20), batch_size=10, transform=t)
        rb.extend(_obs_td(torch.randn(20, 3)))
        rb.sample()
        rb.dumps(tmp_path / "rb")
        t2 = StateEntropyReward(k=2)
        rb2 = TensorDictReplayBuffer(storage=LazyTensorStorage(20), batch_size=10, transform=t2)
        rb2.loads(tmp_path / "rb")
        torch.testing.assert_close(t2.running_var, t.running_var)

    def test_nested_keys(self):
        x = torch.randn(12, 2)
        td = TensorDict({"next": {"agent": {"obs": x}}}, [12])
        t = StateEntropyReward(k=2, in_keys=(("next", "agent", "obs"),), out_keys=(("next", "agent", "ent"),),
                               normalize=False)
        out = t(td)["next", "agent", "ent"].squeeze(-1)
        np.testing.assert_allclose(out.numpy(), np.log(1e-6 + _brute_kth(x.double().numpy(), x.double().numpy(), 2,
                                                                         True)),
                                   rtol=1e-5, atol=1e-6)

    def test_compose_on_buffer(self):
        ens = _ens()
        rb = TensorDictReplayBuffer(storage=LazyTensorStorage(40), batch_size=16,
                                    transform=Compose(PreferenceReward(ens), StateEntropyReward(k=3)))
        rb.extend(_steps(40))
        batch = rb.sample()
        _check_labels(ens, batch)
        assert batch["next", "intrinsic_reward"].shape == (16, 1)

    # ---------------------------------------------------------------- env
    def test_env_storage_reference_single_and_serial(self, caplog):
        rb = TensorDictReplayBuffer(storage=LazyTensorStorage(200))
        t = StateEntropyReward(k=2, reference="storage", reference_buffer=rb, normalize=False)
        env = TransformedEnv(GymEnv("Pendulum-v1"), t)
        with caplog.at_level(logging.WARNING, logger="pref_torchrl.transforms.state_entropy"):
            empty = env.rollout(3)  # buffer empty: no bonus yet, one warning
        assert (empty["next", "intrinsic_reward"] == 0).all()
        assert "reference storage holds 0 states" in caplog.text
        rb.extend(env.rollout(20))
        check_env_specs(env)
        roll = env.rollout(4)
        stored = rb.storage[:]["next", "observation"].double().numpy()
        q = roll["next", "observation"].double().numpy()
        np.testing.assert_allclose(roll["next", "intrinsic_reward"].squeeze(-1).numpy(),
                                   np.log(1e-6 + _brute_kth(q, stored, 2, skip_one_zero=True)), rtol=1e-5, atol=1e-6)
        serial = TransformedEnv(
            SerialEnv(2, lambda: GymEnv("Pendulum-v1")),
            StateEntropyReward(k=2, reference="storage", reference_buffer=rb),
        )
        check_env_specs(serial)
        assert serial.rollout(3)["next", "intrinsic_reward"].shape == (2, 3, 1)
        serial.close()

    def test_env_batch_reference_raises(self):
        env = TransformedEnv(GymEnv("Pendulum-v1"), StateEntropyReward(k=2))
        with pytest.raises(ValueError, match=r"reference='batch'\) cannot run on an env"):
            env.rollout(2)

    # ---------------------------------------------------------------- errors
    @pytest.mark.parametrize("k", [0, -1, 1.5, True])
    def test_bad_k(self, k):
        with pytest.raises(ValueError, match="k must be an integer >= 1"):
            StateEntropyReward(k=k)

    def test_k_not_below_batch_size(self):
        with pytest.raises(ValueError, match="k=5 needs a batch of more than k"):
            StateEntropyReward(k=5)(_obs_td(torch.randn(5, 3)))
        StateEntropyReward(k=4)(_obs_td(torch.randn(5, 3)))  # k = N - 1 is the largest allowed

    def test_other_errors(self):
        with pytest.raises(ValueError, match="reference_buffer"):
            StateEntropyReward(reference="storage")
        with pytest.raises(ValueError, match="reference_buffer is only used"):
            StateEntropyReward(reference_buffer=TensorDictReplayBuffer(storage=LazyTensorStorage(4)))
        with pytest.raises(ValueError, match="reference must be"):
            StateEntropyReward(reference="world")
        with pytest.raises(ValueError, match="exactly one"):
            StateEntropyReward(out_keys=("a", "b"))
        with pytest.raises(TypeError, match="ReplayBuffer or Storage"):
            StateEntropyReward(reference="storage", reference_buffer=[1, 2])
        with pytest.raises(KeyError, match="'observation'"):
            StateEntropyReward(k=1)(TensorDict({"observation": torch.randn(4, 3)}, [4]))
        rb = TensorDictReplayBuffer(storage=LazyTensorStorage(10))
        rb.extend(_obs_td(torch.randn(3, 3)))
        small = StateEntropyReward(k=3, reference="storage", reference_buffer=rb)
        with pytest.raises(ValueError, match="k=3 needs more than k reference states"):
            small(_obs_td(torch.randn(2, 3)))
        with pytest.raises(RuntimeError, match="replay buffer"):
            small._call(TensorDict())


def test_state_entropy_on_an_env_is_finite_from_the_first_step_and_updates_its_statistics():
    """Case 13: no division by the std of one sample; on an env (eval mode) the statistics do update."""
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
    from torchrl.envs import GymEnv, TransformedEnv

    from pref_torchrl.transforms import StateEntropyReward

    torch.manual_seed(0)
    rb = TensorDictReplayBuffer(storage=LazyTensorStorage(500))
    base = GymEnv("Pendulum-v1")
    base.set_seed(0)
    rb.extend(base.rollout(100))
    t = StateEntropyReward(k=2, reference="storage", reference_buffer=rb)
    env = TransformedEnv(base, t)
    assert not t.training  # what TransformedEnv does to its transforms
    roll = env.rollout(30)
    r = roll["next", "intrinsic_reward"].squeeze(-1)
    raw = StateEntropyReward(k=2, reference="storage", reference_buffer=rb, normalize=False)
    assert int(t.count) == 30  # the docstring's promise: statistics update on an env
    assert torch.isfinite(r).all() and r.abs().max() < 50  # it was 5e5 on the first step
    # the first min_count steps pass unscaled: the same as the raw reward's scale
    assert r[:9].abs().max() < 10 and raw.min_count == 10
    with pytest.raises(ValueError, match="min_count must be an integer >= 2, got 1"):
        StateEntropyReward(min_count=1)
