"""SAC's update path in plain tensor operations on the parameters of TorchRL's SAC modules (``agent.update=plain``).

TorchRL's :class:`~torchrl.objectives.DiscreteSACLoss` / :class:`~torchrl.objectives.SACLoss` spend most of
an update in their plumbing, not in arithmetic (``to_module`` parameter swaps, TensorDicts and
distribution objects built per call): with them the trainer's update ran at 0.45-0.58x a plain-PyTorch SAC
update on the online presets' 2 x 64 networks on these 2 cores, with this path at 0.79x on CartPole
(``benchmarks/bench_online_loop.py``). :class:`PlainSACLoss` computes the same
three losses from the same parameter tensors (the loss module's actor, its two stacked critics and their
targets, ``log_alpha``) with the actor's own ``nn`` module, one batched matrix product per critic layer
for both critics (``torch.vmap`` of ``linear``, as TorchRL maps them), and TanhNormal's sample and
log-probability written out in its own order. :class:`PlainActor` is the actor's call in the collector and the
evaluation, :func:`foreach_soft_update` the target update. The optimizer, the target updater's state
and the checkpoint stay TorchRL's, and on CPU the numbers are the same bits (losses, gradients, whole
runs: ``tests/trainers/test_plain_sac.py``), so either path may run a run (``agent.update``).

Written by hand because TorchRL has no such path: its ``torch.compile`` option removes part of the
overhead at a one-off compilation per loss module (and other last bits), and
:class:`~tensordict.nn.CudaGraphModule` needs a GPU.
"""
from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.objectives import DiscreteSACLoss, SACLoss

from ..config.schema import SAC_CRITICS

__all__ = ["PlainActor", "PlainSACLoss", "foreach_soft_update"]


class PlainSACLoss:
    """TorchRL's SAC loss (discrete or continuous, version 2) without its plumbing: batch in, losses out.

    Reads, as the TorchRL module does, ``observation``, ``action``, ``("next", observation)``,
    ``("next", <reward key>)`` and ``("next", "terminated")``, and returns ``loss_actor``,
    ``loss_qvalue``, ``loss_alpha`` and ``alpha`` (what ``loss(batch)`` holds; the sum of the three
    losses is what one update minimises). The gradients reach the module's own parameters: give the
    optimizer what you gave it before.

    Supported: the networks :func:`~pref_torchrl.trainers.agent.make_agent` and
    :func:`~pref_torchrl.trainers.agent.make_qvalue` build (MLP critics of ``Linear`` and ``ReLU``
    layers, two of them, TD(0) targets, no priority weights, ``reduction="mean"``, done states kept).
    Anything else is refused when the object is made, naming what differs (use ``agent.update=torchrl``).

    Args:
        loss (DiscreteSACLoss | SACLoss): the TorchRL loss module whose parameters are used.
        critics (str): how the two critics are computed (``agent.critics``): ``"batched"``, one batched
            matrix product per layer for both (``torch.vmap``, as TorchRL maps them: TorchRL's bits), or
            ``"separate"``, each critic's layers as ``nn.Linear`` computes them (one ``addmm`` each, bias
            fused). ``separate`` ran the update 1.1-1.3x faster on 2 x 64 critics on these 2 cores, and its
            losses and gradients agree with TorchRL's to 4e-7 of their largest entry
            (``tests/trainers/test_plain_sac.py``), but not to the bit, so whole runs differ: it is a setting
            of the results.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import OneHot
        >>> from pref_torchrl.trainers.agent import AgentConfig, make_agent, make_loss, make_qvalue
        >>> from pref_torchrl.trainers.plain_sac import PlainSACLoss
        >>> cfg, dims = AgentConfig(hidden=(16,)), {"observation_dim": 4, "discrete": True, "num_actions": 2,
        ...                                         "action_dim": 2}
        >>> loss, _ = make_loss(cfg, make_agent(cfg, OneHot(2), dims), make_qvalue(cfg, dims), dims, "reward")
        >>> batch = TensorDict({"observation": torch.randn(8, 4), "action": torch.eye(2)[torch.arange(8) % 2],
        ...                     "next": {"observation": torch.randn(8, 4), "reward": torch.randn(8, 1),
        ...                              "done": torch.zeros(8, 1, dtype=torch.bool),
        ...                              "terminated": torch.zeros(8, 1, dtype=torch.bool)}}, [8])
        >>> ours, theirs = PlainSACLoss(loss)(batch), loss(batch.clone())
        >>> all(torch.allclose(ours[k], theirs[k], atol=1e-6) for k in ("loss_actor", "loss_qvalue", "loss_alpha"))
        True
    """

    def __init__(self, loss: DiscreteSACLoss | SACLoss, critics: str = "batched") -> None:
        if critics not in SAC_CRITICS:
            raise ValueError(f"critics={critics!r} is not allowed: one of {list(SAC_CRITICS)}")
        self.batched = critics == "batched"
        self.discrete = isinstance(loss, DiscreteSACLoss)
        if not self.discrete and not isinstance(loss, SACLoss):
            raise TypeError(f"PlainSACLoss computes DiscreteSACLoss or SACLoss, got {type(loss).__name__}")
        _check_supported(loss, self.discrete)
        self.loss = loss
        actor = loss.actor_network
        self.actor_forward = _written_out(actor.module[0].module)  # the nn module behind the TensorDictModule
        self.dist_class, self.dist_kwargs = actor.module[-1].distribution_class, actor.module[-1].distribution_kwargs
        keys = loss.tensor_keys
        self.reward_key, self.terminated_key, self.action_key = ("next", keys.reward), ("next", keys.terminated), \
            keys.action
        self.obs_key = actor.in_keys[0]
        self.affine = None
        if not self.discrete:  # TanhNormal's affine part: only for bounds other than [-1, 1]
            low, high = self.dist_kwargs["low"], self.dist_kwargs["high"]
            if bool((high != 1.0).any()) or bool((low != -1.0).any()):
                self.affine = ((high + low) / 2, (high - low) / 2)
        # the critics' layers in order: (weight, bias) of each Linear, stacked over the two critics [2, ...]
        self.critic = _linear_layers(loss.qvalue_network.module, loss.qvalue_network_params)
        self.target_critic = _linear_layers(loss.qvalue_network.module, loss.target_qvalue_network_params)
        self.detached_critic = [(w.detach(), b.detach()) for w, b in self.critic]  # (views: they follow Adam)
        # separate: the per-critic views of the tensors no gradient reaches, made once (the critic's own are
        # unbound per call, for autograd)
        self._views = {} if self.batched else {id(self.target_critic): _per_critic(self.target_critic),
                                               id(self.detached_critic): _per_critic(self.detached_critic)}

    @property
    def tensor_keys(self):
        """The keys the loss reads (its TorchRL module's ``tensor_keys``)."""
        return self.loss.tensor_keys

    def _alpha(self) -> torch.Tensor:
        loss = self.loss
        if loss.min_log_alpha is not None or loss.max_log_alpha is not None:  # as TorchRL's ``_alpha``
            loss.log_alpha.data.clamp_(loss.min_log_alpha, loss.max_log_alpha)
        with torch.no_grad():
            return loss.log_alpha.exp()

    def _rsample(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The continuous actor's reparameterised action and its log-probability: TorchRL's
        ``TanhNormal.rsample_and_log_prob`` written out, the same operations in the same order (building its
        distribution and transform objects twice per update cost Pendulum's update a third of its rate)."""
        loc, scale = self.actor_forward(observation)
        noise = torch.empty(loc.shape, dtype=loc.dtype, device=loc.device).normal_()  # Normal.rsample's draw
        preimage = loc + noise * scale
        # in TanhNormal's order (the order autograd sums the preimage's gradients in): the action, the Normal's
        # log-density, then TanhTransform's log|det J| plus (bounds other than [-1, 1]) the affine part's
        squashed = _SafeTanh.apply(preimage)
        action = squashed if self.affine is None else self.affine[0] + self.affine[1] * squashed
        normal = -((preimage - loc) ** 2) / (2 * scale**2) - scale.log() - math.log(math.sqrt(2 * math.pi))
        normal = normal.sum(-1)
        ladj = 2.0 * (math.log(2.0) - preimage - nn.functional.softplus(-2.0 * preimage))
        if self.affine is not None:
            ladj = ladj + torch.abs(self.affine[1]).log().expand(preimage.shape)
        return action, normal - ladj.sum(-1)

    def _critics(self, layers, x: torch.Tensor) -> torch.Tensor:
        """The two critics of ``layers`` (the critic's, its detached views or the target's) on ``x``:
        ``[2, B, out]``."""
        if self.batched:
            return _stacked_mlp(layers, x)
        per_critic = self._views.get(id(layers))
        return _separate_mlp(_per_critic(layers) if per_critic is None else per_critic, x)

    def _dist(self, observation: torch.Tensor):
        """The discrete actor's distribution (the continuous one is sampled by :meth:`_rsample`)."""
        return self.dist_class(logits=self.actor_forward(observation), **self.dist_kwargs)

    def __call__(self, batch: TensorDictBase) -> dict[str, torch.Tensor]:
        obs, next_obs = batch.get(self.obs_key), batch.get(("next", self.obs_key))
        action = batch.get(self.action_key)
        reward, terminated = batch.get(self.reward_key), batch.get(self.terminated_key)
        loss = self.loss
        alpha = self._alpha()
        not_terminated = (~terminated).int()
        gamma = loss.value_estimator.gamma
        if self.discrete:
            with torch.no_grad():  # the target: the exact expectation over the actions
                next_prob = self._dist(next_obs).probs
                next_log_prob = torch.log(torch.where(next_prob == 0, 1e-8, next_prob))
                next_q = self._critics(self.target_critic, next_obs)  # [2, B, A]
                next_value = (next_prob * (_min2(next_q) - alpha * next_log_prob)).sum(-1).unsqueeze(-1)
                target = (reward + gamma * not_terminated * next_value).squeeze(-1)
            q = self._critics(self.critic, obs)  # [2, B, A]
            chosen = (q * action.to(torch.float)).sum(-1)
            loss_qvalue = nn.functional.mse_loss(chosen, target.expand_as(chosen), reduction="none").sum(0).mean()
            dist = self._dist(obs)
            prob, log_prob = dist.probs, dist.logits
            # the actor's critic is detached (TorchRL: detached parameters, the same values)
            loss_actor = (prob * (alpha * log_prob - _min2(q.detach()))).sum(-1).mean()
            entropy_term = (log_prob * prob).sum(-1).detach()
        else:
            with torch.no_grad():
                next_action, next_log_prob = self._rsample(next_obs)
                next_q = self._critics(self.target_critic, torch.cat([next_obs, next_action], -1))  # [2, B, 1]
                next_value = _min2(next_q - alpha * next_log_prob.unsqueeze(-1))
                target = (reward + gamma * not_terminated * next_value).squeeze(-1)
            q = self._critics(self.critic, torch.cat([obs, action], -1)).squeeze(-1)  # [2, B]
            loss_qvalue = nn.functional.mse_loss(q, target.expand_as(q), reduction="none").sum(0).mean()
            new_action, log_prob = self._rsample(obs)
            q_pi = self._critics(self.detached_critic, torch.cat([obs, new_action], -1)).min(0)[0].squeeze(-1)
            loss_actor = (alpha * log_prob - q_pi).mean()
            entropy_term = log_prob.detach()
        target_entropy = loss.target_entropy
        loss_alpha = (-loss.log_alpha * (entropy_term + target_entropy)).mean()
        return {"loss_actor": loss_actor, "loss_qvalue": loss_qvalue, "loss_alpha": loss_alpha, "alpha": alpha}


def _written_out(net: nn.Module):
    """``net``'s forward as plain ops where it is make_agent's (an MLP of ``Linear`` and ``ReLU``, then, for a
    continuous actor, ``NormalParamExtractor`` with its default ``biased_softplus_1.0``): the same operations
    without the module calls (about 10 per actor pass, each some microseconds of Python); else ``net`` itself."""
    from tensordict.nn import NormalParamExtractor
    from tensordict.nn.utils import biased_softplus
    from torchrl.modules import MLP

    original, extractor = net, None
    if isinstance(net, nn.Sequential) and not isinstance(net, MLP) and len(net) == 2 and \
            isinstance(net[1], NormalParamExtractor):
        net, extractor = net[0], net[1]
    if type(net) is not MLP or getattr(net, "squeeze_output", False):
        return original
    layers = list(net)
    if not layers or not all(isinstance(m, (nn.Linear, nn.ReLU)) for m in layers) or \
            not isinstance(layers[-1], nn.Linear) or any(m.bias is None for m in layers if isinstance(m, nn.Linear)):
        return original
    if extractor is not None and type(extractor.scale_mapping) is not biased_softplus:
        return original

    def forward(x: torch.Tensor):
        for m in layers:
            x = nn.functional.linear(x, m.weight, m.bias) if isinstance(m, nn.Linear) else torch.relu(x)
        if extractor is None:
            return x
        loc, scale = x.chunk(2, -1)  # NormalParamExtractor's forward, its biased softplus inlined
        mapping = extractor.scale_mapping
        scale = (nn.functional.softplus(scale + mapping.bias) + mapping.min_val).clamp_min(extractor.scale_lb)
        return loc, scale

    return forward


class _SafeTanh(torch.autograd.Function):
    """TorchRL's ``safetanh_noeps`` (tanh clamped inside (-1, 1); the gradient ``1 - output^2`` of the clamped
    output), the same arithmetic forward and backward, as a ``forward(ctx, ...)`` Function: TorchRL's
    ``setup_context`` form makes every call bind its arguments through ``inspect.signature`` (its two calls were
    3% of a Pendulum update under cProfile)."""

    @staticmethod
    def forward(ctx, preimage: torch.Tensor) -> torch.Tensor:
        lim = 1.0 - torch.finfo(preimage.dtype).resolution
        output = preimage.tanh().clamp(-lim, lim)
        ctx.save_for_backward(output)
        return output

    @staticmethod
    def backward(ctx, grad: torch.Tensor) -> torch.Tensor:
        (output,) = ctx.saved_tensors
        return grad * (1 - output.pow(2))


def _min2(q: torch.Tensor) -> torch.Tensor:
    """``q.min(0)[0]`` of two stacked critics' values where no gradient flows through it: the same values
    (a minimum is exact) without the indices ``min(dim)`` also computes."""
    return torch.minimum(q[0], q[1])


def _check_supported(loss, discrete: bool) -> None:
    """Refuses a loss module whose forward :class:`PlainSACLoss` does not reproduce, naming what differs."""
    from torchrl.modules import OneHotCategorical, TanhNormal
    from torchrl.objectives.value import TD0Estimator

    problems = []
    if loss.num_qvalue_nets != 2:
        problems.append(f"num_qvalue_nets={loss.num_qvalue_nets} (2 supported)")
    if loss.loss_function != "l2":
        problems.append(f"loss_function={loss.loss_function!r} ('l2' supported)")
    if loss.reduction != "mean":
        problems.append(f"reduction={loss.reduction!r} ('mean' supported)")
    if getattr(loss, "skip_done_states", False):
        problems.append("skip_done_states=True")
    if not discrete and getattr(loss, "_version", 2) != 2:
        problems.append("SAC version 1 (a value network)")
    if discrete and loss.action_space not in ("one-hot", "one_hot"):
        problems.append(f"action_space={loss.action_space!r} ('one-hot' supported)")
    if not isinstance(loss.value_estimator, TD0Estimator) or loss.value_estimator.average_rewards:
        problems.append(f"value estimator {type(loss.value_estimator).__name__} (TD0 without reward averaging "
                        "supported)")
    if getattr(loss, "use_prioritized_weights", False) not in (False, "auto"):
        problems.append("prioritized weights")
    try:
        _linear_layers(loss.qvalue_network.module, loss.qvalue_network_params)
    except ValueError as err:
        problems.append(str(err))
    dist_class = loss.actor_network.module[-1].distribution_class
    dist_kwargs = set(loss.actor_network.module[-1].distribution_kwargs)
    if discrete and dist_class is not OneHotCategorical:
        problems.append(f"a discrete actor's {dist_class.__name__} (OneHotCategorical supported)")
    if not discrete and (dist_class is not TanhNormal or not dist_kwargs <= {"low", "high"}):
        problems.append(f"an actor's {dist_class.__name__} with {sorted(dist_kwargs)} (TanhNormal with low and high "
                        "supported: its defaults, no tanh_loc)")
    if len(loss.actor_network.in_keys) != 1:
        problems.append(f"an actor reading {loss.actor_network.in_keys} (one observation key supported)")
    if problems:
        raise ValueError("agent.update='plain' cannot compute this SAC loss: " + "; ".join(problems)
                         + ". Use agent.update=torchrl (TorchRL's loss module) for it")


def _linear_layers(net: nn.Module, params: TensorDictBase) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """``[(weight [K, out, in], bias [K, out]), ...]`` of an MLP of ``Linear`` layers with ``ReLU`` between
    them, read from ``params`` (the loss module's stacked parameters of ``net``) in the layers' order."""
    modules = list(net)
    flat = params.flatten_keys(".")
    layers = []
    for index, module in enumerate(modules):
        if isinstance(module, nn.Linear):
            if module.bias is None:
                raise ValueError(f"a critic Linear layer without bias (layer {index})")
            layers.append((flat[f"module.{index}.weight"], flat[f"module.{index}.bias"]))
        elif not isinstance(module, nn.ReLU):
            raise ValueError(f"a critic layer {type(module).__name__} (Linear and ReLU supported)")
    if not layers or not isinstance(modules[-1], nn.Linear):
        raise ValueError("a critic that does not end with a Linear layer")
    return layers


def _mlp(layers, x: torch.Tensor) -> torch.Tensor:
    for i, (w, b) in enumerate(layers):
        x = nn.functional.linear(x, w, b)
        if i < len(layers) - 1:
            x = torch.relu(x)
    return x


def _stacked_mlp(layers, x: torch.Tensor) -> torch.Tensor:
    """The K critics at once on the shared input ``x [B, D]``: ``[K, B, out]``.

    ``torch.vmap`` over the stacked weights, as TorchRL's loss maps its critic: the same batched kernels, so
    the same bits. (One ``torch.baddbmm`` per layer is 30% faster on 2 x 64 critics but its gradients differ
    from TorchRL's in the last bit from 2 x 256 on: 3e-8 to 5e-7, enough for the default CartPole run to end
    at rho 0.884 instead of 0.919.)"""
    return torch.vmap(_mlp, in_dims=(0, None))(layers, x)


def _separate_mlp(layers, x: torch.Tensor) -> torch.Tensor:
    """The K critics (``layers``: :func:`_per_critic`'s lists) one after the other, each layer one ``addmm``
    as ``nn.Linear`` computes it: ``[K, B, out]``.

    Faster than :func:`_stacked_mlp` on small critics on CPU (a batched product and a separate broadcast bias
    add cost more than K fused ``addmm``s: 10-30% of a 2 x 64 update here), but the bias enters the product's
    accumulation, so the last bits differ from TorchRL's."""
    return torch.stack([_mlp(critic, x) for critic in layers])


def _per_critic(layers) -> list:
    """``[[(weight, bias) of each layer] of each critic]``: views of the stacked ``[(weight [K, ...], bias
    [K, ...])]`` (unbind, not ``w[k]``: one backward, a stack, per parameter, not a zero-filled copy per critic)."""
    return list(zip(*[tuple(zip(w.unbind(0), b.unbind(0), strict=True)) for w, b in layers], strict=True))


def foreach_soft_update(target) -> None:
    """TorchRL's :class:`~torchrl.objectives.SoftUpdate` step, one ``torch._foreach_lerp_`` over all its
    parameter pairs instead of a loop over a TensorDict (the same ``lerp_``, so the same numbers; 0.6 ms of
    the update's 8 down to a few microseconds for 2 x 64 critics)."""
    if not target.initialized:
        raise RuntimeError("the target updater must be initialized (init_()) before its first step")
    pairs = getattr(target, "_foreach_pairs", None)
    if pairs is None:
        sources, targets = [], []
        for key, param in target._sources.items(True, True):
            sources.append(param.data)
            targets.append(target._targets.get(("target_" + key) if isinstance(key, str)
                                               else ("target_" + key[0], *key[1:])).data)
        pairs = target._foreach_pairs = (targets, sources)
    torch._foreach_lerp_(pairs[0], pairs[1], 1 - target.eps)


class PlainActor(TensorDictModuleBase):
    """The actor :func:`~pref_torchrl.trainers.agent.make_agent` builds, as the collector and the evaluation
    call it, without TensorDict plumbing: one call of its network on the observation, its distribution, and
    the action the exploration type asks for (``RANDOM``: ``rsample`` where the distribution has one, else
    ``sample``; ``DETERMINISTIC``: ``deterministic_sample``), written with the distribution's parameters under
    the actor's own keys. The same draws from the same generator as the actor, so the same actions (a
    ``ProbabilisticActor`` call costs 0.9 ms on CartPole's 2 x 64 actor here, this one 0.3 ms).

    Args:
        actor (ProbabilisticActor): the actor (its parameters are used, not copied).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import OneHot
        >>> from pref_torchrl.trainers.agent import AgentConfig, make_agent
        >>> from pref_torchrl.trainers.plain_sac import PlainActor
        >>> actor = make_agent(AgentConfig(hidden=(16,)), OneHot(2), {"observation_dim": 4, "discrete": True,
        ...                    "num_actions": 2, "action_dim": 2})
        >>> td = TensorDict({"observation": torch.randn(3, 4)}, [3])
        >>> _ = torch.manual_seed(0); theirs = actor(td.clone())["action"]
        >>> _ = torch.manual_seed(0); ours = PlainActor(actor)(td.clone())["action"]
        >>> torch.equal(ours, theirs)
        True
    """

    def __init__(self, actor) -> None:
        super().__init__()
        module, probabilistic = actor.module[0], actor.module[-1]
        if len(actor.module) != 2 or len(module.in_keys) != 1 or getattr(probabilistic, "return_log_prob", False):
            raise ValueError("PlainActor calls an actor of one network on one observation key and its "
                             "distribution (make_agent's); use agent.update=torchrl for other actors")
        self.actor = actor  # its parameters stay the actor's (and its state dict the checkpoint's)
        self.in_keys, self.out_keys = list(module.in_keys), list(actor.out_keys)
        self.param_keys, self.action_key = list(module.out_keys), probabilistic.out_keys[0]
        self.dist_class, self.dist_kwargs = probabilistic.distribution_class, probabilistic.distribution_kwargs
        self.dist_keys = list(probabilistic.dist_keys)
        self.default_interaction = probabilistic.default_interaction_type

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        out, action = self._call(tensordict.get(self.in_keys[0]))
        for key, value in zip(self.param_keys, out, strict=True):
            tensordict.set(key, value)
        tensordict.set(self.action_key, action)
        return tensordict

    def act(self, observation: torch.Tensor) -> torch.Tensor:
        """The action alone (what :class:`~pref_torchrl.envs.plain_loop.PlainEnvLoop` steps with): the same
        draw as :meth:`forward`'s, without a TensorDict."""
        return self._call(observation)[1]

    def _call(self, observation: torch.Tensor) -> tuple[tuple, torch.Tensor]:
        out = self.actor.module[0].module(observation)
        out = out if isinstance(out, tuple) else (out,)
        dist = self.dist_class(**dict(zip(self.dist_keys, out, strict=True)), **self.dist_kwargs)
        kind = exploration_type() or self.default_interaction
        if kind is ExplorationType.DETERMINISTIC:
            action = dist.deterministic_sample
        elif kind is ExplorationType.RANDOM:
            action = dist.rsample() if dist.has_rsample else dist.sample()
        else:
            raise ValueError(f"PlainActor draws RANDOM or DETERMINISTIC actions, not {kind}")
        return out, action
