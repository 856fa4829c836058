"""One LCSAC update written plainly, to read the algorithm in one place: the networks' own forward
passes, one loss at a time, standard autograd. It changes the agent exactly as
:meth:`lanro.agent.lcsac.LcsacAgent.update` does (the same random draws in the same order, the same
optimisers), up to floating point; ``tests/train/test_reference_update.py`` checks that. The fast
update computes the same three losses from one shared forward pass (each critic's state block once for
the data and the policy's action, the instruction encoded once for the actor's state and next state,
the five language encoders as one grouped GRU with a hand-written backward) and is what training runs.

The update, per batch of (s, instruction g, a, r, s', done, discount):

1. Bellman target, without gradients: a' ~ pi(.|s', g) with log-probability log pi(a'|s', g);
   y = r + discount (1 - done) (min_j Q'_j(s', a', g) - alpha log pi(a'|s', g)), the minimum over the
   target critics (a random subset of them for an ensemble), clipped to [-1/(1-gamma), 0].
2. Critic loss: sum over the critics of the mean squared error between Q_i(s, a, g) and y.
3. Actor loss: mean of alpha log pi(a~|s, g) - Q(s, a~, g) for a reparameterised a~ ~ pi(.|s, g), Q the
   minimum over the critics (their mean for an ensemble), the critics frozen; optionally divided by the
   batch's mean |Q| and plus ``bc_weight`` times behaviour cloning.
4. Temperature loss (when auto-tuned): -log alpha (log pi(a~|s, g) + target entropy), mean.
5. One Adam step of each optimiser on its own loss's gradients (the actor's loss sees the critics as
   they were before this step), then every ``target_every`` updates Q' <- Q' + tau (Q - Q').
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from lanro.agent.batch import Batch
from lanro.agent.lcsac import LcsacAgent, cloning_loss
from lanro.agent.networks import Instructions
from lanro.agent.squashed_gaussian import squashed_sample


def reference_update(agent: LcsacAgent, batch: Batch) -> dict[str, float]:
    """One update of ``agent`` on ``batch``, written plainly; returns what ``agent.update`` returns."""
    config = agent.config
    batch = batch.to(agent.device)
    state = agent.normaliser.normalise(batch.state)
    next_state = agent.normaliser.normalise(batch.next_state)
    goal = Instructions(batch.instruction)
    alpha = agent.alpha
    targets = agent.target_members()  # an ensemble draws its subset first, from the agent's generator

    # 1. the Bellman target
    with torch.no_grad():
        next_action, next_log_prob = agent.actor.sample(next_state, goal, agent.generator)
        next_q = torch.stack([target(next_state, next_action, goal) for target in targets]).min(dim=0).values
        discount = config.gamma if batch.discount is None else batch.discount
        target = batch.reward + discount * (1.0 - batch.terminated) * (next_q - alpha * next_log_prob)
        if config.clip_target:
            target = target.clamp(agent.q_min, 0.0)

    # the policy's action in s (drawn after a', as the fast update draws them)
    mean, log_std = agent.actor.distribution(state, goal)
    action, log_prob = squashed_sample(mean, log_std, agent.generator)

    optimisers = [agent.critic_optimiser, agent.actor_optimiser]
    if config.alpha is None:
        optimisers.append(agent.alpha_optimiser)
    for optimiser in optimisers:
        optimiser.zero_grad(set_to_none=True)

    # 2. the critics
    critics = list(agent.critics.members)
    q_data = torch.stack([critic(state, batch.action, goal) for critic in critics])
    critic_loss = sum(F.mse_loss(q, target) for q in q_data)
    critic_loss.backward()

    # 3. the actor, through frozen critics
    for critic in critics:
        critic.requires_grad_(False)
    try:
        q_all = torch.stack([critic(state, action, goal) for critic in critics])
    finally:
        for critic in critics:
            critic.requires_grad_(True)
    q_pi = q_all.mean(dim=0) if config.ensemble else q_all.min(dim=0).values
    actor_loss = (alpha * log_prob - q_pi).mean()
    if config.bc_normalise:
        actor_loss = actor_loss / q_pi.detach().abs().mean().clamp_min(1e-6)
    bc_loss = torch.zeros((), device=agent.device)
    if config.bc_weight > 0:
        bc_loss = cloning_loss(torch.tanh(mean), batch.action, batch.cloned)
        actor_loss = actor_loss + config.bc_weight * bc_loss
    actor_loss.backward()

    # 4. the temperature
    alpha_loss = torch.zeros((), device=agent.device)
    if config.alpha is None:
        alpha_loss = -(agent.log_alpha * (log_prob.detach() + agent.target_entropy)).mean()
        alpha_loss.backward()

    # 5. the steps, and the targets every target_every updates
    for optimiser in optimisers:
        optimiser.step()
    agent.updates += 1
    if agent.updates % config.target_every == 0:
        with torch.no_grad():
            for online, lagged in zip(agent.critics.parameters(), agent.targets.parameters(), strict=True):
                lagged.lerp_(online, config.tau)
    return {
        "critic_loss": float(critic_loss.detach()),
        "actor_loss": float(actor_loss.detach()),
        "alpha_loss": float(alpha_loss.detach()),
        "bc_loss": float(bc_loss.detach()),
        "alpha": alpha,
        "q": float(q_data[0].mean().detach()),
        "entropy": float(-log_prob.mean().detach()),
    }
