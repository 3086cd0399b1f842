"""SAC agents from TorchRL parts: continuous (SACLoss) or discrete (DiscreteSACLoss).

Plain helper functions in the style of TorchRL's sota-implementations (``make_agent``,
``make_loss``, ``make_optimizers``).
"""
from __future__ import annotations

import torch
from tensordict.nn import InteractionType, NormalParamExtractor, TensorDictModule
from torch import nn
from torch.optim.adam import adam as _adam
from torchrl.modules import MLP, OneHotCategorical, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import DiscreteSACLoss, SACLoss, SoftUpdate, group_optimizers

from ..config.schema import AgentConfig  # the settings (and their checks) live in the schema

__all__ = ["AgentConfig", "make_agent", "make_qvalue", "make_loss", "make_optimizers"]


def make_agent(cfg: AgentConfig, action_spec, dims: dict, device="cpu") -> ProbabilisticActor:
    """The actor: tanh-Gaussian for a continuous action spec, one-hot categorical for a discrete one.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import OneHot
        >>> from pref_torchrl.trainers.agent import AgentConfig, make_agent
        >>> actor = make_agent(AgentConfig(hidden=(16,)), OneHot(2), {"observation_dim": 4, "discrete": True,
        ...                    "num_actions": 2, "action_dim": 2})
        >>> actor(TensorDict({"observation": torch.randn(3, 4)}, [3]))["action"].sum(-1).tolist()
        [1, 1, 1]
    """
    obs_dim = dims["observation_dim"]
    if dims["discrete"]:
        net = MLP(in_features=obs_dim, out_features=dims["num_actions"], num_cells=list(cfg.hidden),
                  activation_class=nn.ReLU, device=device)
        module = TensorDictModule(net, in_keys=["observation"], out_keys=["logits"])
        return ProbabilisticActor(module, in_keys=["logits"], out_keys=["action"], spec=action_spec,
                                  distribution_class=OneHotCategorical, return_log_prob=False,
                                  default_interaction_type=InteractionType.RANDOM)
    act_dim = dims["action_dim"]
    net = nn.Sequential(
        MLP(in_features=obs_dim, out_features=2 * act_dim, num_cells=list(cfg.hidden), activation_class=nn.ReLU,
            device=device),
        NormalParamExtractor(scale_mapping="biased_softplus_1.0"),
    )
    module = TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"])
    space = action_spec.space
    return ProbabilisticActor(module, in_keys=["loc", "scale"], spec=action_spec, distribution_class=TanhNormal,
                              distribution_kwargs={"low": space.low.to(device), "high": space.high.to(device)},
                              return_log_prob=False, default_interaction_type=InteractionType.RANDOM)


def make_qvalue(cfg: AgentConfig, dims: dict, device="cpu") -> TensorDictModule:
    """The critic: Q(s, a) for continuous actions, Q(s, .) over all actions for discrete ones."""
    obs_dim = dims["observation_dim"]
    if dims["discrete"]:
        net = MLP(in_features=obs_dim, out_features=dims["num_actions"], num_cells=list(cfg.hidden),
                  activation_class=nn.ReLU, device=device)
        return TensorDictModule(net, in_keys=["observation"], out_keys=["action_value"])
    net = MLP(in_features=obs_dim + dims["action_dim"], out_features=1, num_cells=list(cfg.hidden),
              activation_class=nn.ReLU, device=device)
    return ValueOperator(net, in_keys=["observation", "action"])


def make_loss(cfg: AgentConfig, actor, qvalue, dims: dict, reward_key: str = "pref_reward"):
    """SAC loss reading ``("next", reward_key)``, its value estimator and target updater."""
    if dims["discrete"]:
        loss = DiscreteSACLoss(actor, qvalue, action_space="one-hot", num_actions=dims["num_actions"],
                               num_qvalue_nets=2,
                               loss_function="l2", alpha_init=cfg.alpha_init,
                               target_entropy_weight=cfg.target_entropy_weight, delay_qvalue=True)
    else:
        loss = SACLoss(actor, qvalue, num_qvalue_nets=2, loss_function="l2", alpha_init=cfg.alpha_init,
                       delay_actor=False, delay_qvalue=True)
    loss.set_keys(reward=reward_key)
    loss.make_value_estimator(gamma=cfg.gamma)
    return loss, SoftUpdate(loss, eps=1.0 - cfg.tau)


def make_optimizers(cfg: AgentConfig, loss) -> torch.optim.Optimizer:
    """One Adam over the actor, critic and temperature, each its own parameter group (a :class:`GroupedAdam`).

    The sota SAC scripts' three Adams (actor, critic, ``log_alpha``) joined by torchrl's
    ``group_optimizers``: one ``zero_grad`` / ``step`` / ``state_dict`` for the whole update.
    Adam steps each parameter group on its own, so the result is the same as stepping the three
    optimizers one after the other. ``param_groups`` are in the order actor, critic, alpha.

    Examples:
        >>> from pref_torchrl.trainers.agent import AgentConfig, make_agent, make_loss, make_optimizers, make_qvalue
        >>> from torchrl.data import OneHot
        >>> cfg = AgentConfig(hidden=(16,))
        >>> dims = {"observation_dim": 4, "discrete": True, "num_actions": 2, "action_dim": 2}
        >>> loss, _ = make_loss(cfg, make_agent(cfg, OneHot(2), dims), make_qvalue(cfg, dims), dims)
        >>> optimizer = make_optimizers(cfg, loss)
        >>> type(optimizer).__name__, len(optimizer.param_groups), optimizer.param_groups[2]["lr"]
        ('GroupedAdam', 3, 0.0003)
    """
    actor_params = list(loss.actor_network_params.flatten_keys().values())
    critic_params = list(loss.qvalue_network_params.flatten_keys().values())
    # foreach: one fused kernel per step over each group's tensors (on CPU torch defaults to the per-tensor
    # loop); the same arithmetic, bit for bit (tests/trainers/test_plain_sac.py)
    grouped = group_optimizers(
        torch.optim.Adam(actor_params, lr=cfg.lr, foreach=True),
        torch.optim.Adam(critic_params, lr=cfg.lr, foreach=True),
        torch.optim.Adam([loss.log_alpha], lr=cfg.lr, foreach=True),
    )
    return GroupedAdam(grouped.param_groups)  # the same groups, stepped together


class GroupedAdam(torch.optim.Adam):
    """``torch.optim.Adam`` whose step updates the parameter groups that share their settings in one call of
    the functional ``adam``: the three groups of a SAC update (actor, critic, temperature, one learning rate)
    in one pass of foreach kernels instead of three. Adam's arithmetic is per tensor, so the numbers are
    those of ``Adam.step`` to the bit (``tests/trainers/test_plain_sac.py``); the groups, the state and the
    state dict are ``Adam``'s (a checkpoint of either loads into the other). Written by hand because
    ``Adam.step`` loops over the groups: the two extra passes were about 3% of a 2 x 64 SAC update here.

    Args:
        params: as for ``torch.optim.Adam`` (parameters or parameter groups).
        **kwargs: ``torch.optim.Adam``'s settings.

    Examples:
        >>> import torch
        >>> from pref_torchrl.trainers.agent import GroupedAdam
        >>> ends = []
        >>> for cls in (torch.optim.Adam, GroupedAdam):
        ...     a, b = torch.nn.Parameter(torch.ones(3)), torch.nn.Parameter(torch.ones(2))
        ...     opt = cls([{"params": [a]}, {"params": [b]}], lr=0.1, foreach=True)
        ...     for _ in range(3):
        ...         opt.zero_grad(); (a.pow(2).sum() + 2 * b.sum()).backward(); opt.step()
        ...     ends.append(torch.cat([a, b]).detach())
        >>> torch.equal(*ends), ends[1][0].item() < 1
        (True, True)
    """

    @torch.no_grad()
    def step(self, closure=None):
        """One Adam step of every group (``closure``: re-evaluates the loss, as for ``Adam.step``)."""
        if any(group["differentiable"] or group["capturable"] or group["fused"] for group in self.param_groups):
            return super().step(closure)  # the paths this does not merge: Adam's own step
        loss = None
        if closure is not None:
            with torch.enable_grad():
                loss = closure()
        merged: dict[tuple, tuple[list, ...]] = {}
        for group in self.param_groups:
            settings = tuple((k, v) for k, v in sorted(group.items()) if k != "params")
            lists = merged.setdefault(settings, ([], [], [], [], [], [], [False]))
            lists[6][0] |= self._init_group(group, *lists[:6])
        for settings, (params, grads, exp_avgs, exp_avg_sqs, max_exp_avg_sqs, state_steps, complex_) in \
                merged.items():
            group = dict(settings)
            beta1, beta2 = group["betas"]
            _adam(params, grads, exp_avgs, exp_avg_sqs, max_exp_avg_sqs, state_steps,
                  amsgrad=group["amsgrad"], has_complex=complex_[0], beta1=beta1, beta2=beta2,
                  lr=group["lr"], weight_decay=group["weight_decay"], eps=group["eps"],
                  maximize=group["maximize"], foreach=group["foreach"], capturable=False, differentiable=False,
                  fused=False, grad_scale=getattr(self, "grad_scale", None), found_inf=getattr(self, "found_inf", None),
                  decoupled_weight_decay=group["decoupled_weight_decay"])
        return loss
