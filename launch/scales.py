"""The report's experiments: every scale of ``run_all`` as a table of :class:`Experiment` s.

``launch/run_all.py --scale NAME`` runs the experiments of ``SCALES[NAME]``;
``python launch/report.py results/NAME`` aggregates the same experiments into their tables and
draws the figures, so a scale's tables are regenerated from its tracked runs alone.

Examples:
    >>> from scales import SCALES
    >>> exp = SCALES["feedback"]["feedback_door_open"]
    >>> exp.pool, exp.reference, exp.also_at
    ('door_open', 'pebble_uniform', (0.98,))
    >>> from pathlib import Path
    >>> exp.runs_dir(Path("results/feedback"), "feedback_door_open").as_posix()
    'results/feedback/runs'
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

__all__ = ["ABLATIONS", "FEEDBACK", "FULL_OVERRIDES", "H1", "H2", "H3", "ONLINE_METAWORLD_METHODS", "ONLINE_METHODS",
           "ONLINE_LEARNERS", "ONLINE_MORE_SEEDS", "ONLINE_QPA_METHODS", "ONLINE_SEEDS",
           "ONLINE_SMALL_BUDGET", "ONLINE_SMALL_BUDGET_MORE_SEEDS", "ONLINE_TASKS", "PENDULUM", "QPA",
           "SCALE_OVERRIDES", "SCALES",
           "LEAD_POOLS", "LEAD_SEEDS", "LEADS", "STABILITY", "SUITE_LEADS", "SUITE_METHODS", "SUITE_POOLS", "TIES",
           "Experiment"]

H1 = ["hybrid", "pebble_uniform", "seqrank_root"]
H2 = ["seqrank_root", "no_ucb_lcb", "hybrid"]  # SeqRank alone, + dethroning, + UCB/LCB pseudo-labels
H3 = ["seqrank_root", "proximity", "no_ucb_lcb", "hybrid"]  # random vs proximity vs dethroning (+ UCB/LCB)
ABLATIONS = ["hybrid", "hybrid_paired", "no_transitivity", "no_ucb_lcb", "no_dethroning", "threshold",
             "proximity", "seqrank_root", "seqrank_sequential", "pebble_uniform", "pebble_disagreement",
             "pebble_entropy"]
# door-open is learnt within 10-20 queries: evaluate every 2 queries to tell the methods apart
# (the quick scale predates update_at; the feedback scale evaluates every 2 queries up to 20 anyway)
FINE = ("budget=40", "update_every=2", "update_at=null")
# every method under one protocol (conf/reward_benchmark.yaml), against PEBBLE uniform
FEEDBACK = ["ranked_insertion", "closure_gain", "lire_insertion", "hybrid", "seqrank_root", "pebble_uniform",
            "pebble_disagreement"]
# the tie-rule comparison: the graph methods most and least touched by ties, against both PEBBLE rules
TIES = ["ranked_insertion", "hybrid", "pebble_uniform", "pebble_disagreement"]


@dataclass(frozen=True)
class Experiment:
    """One Hydra multirun: ``methods`` x ``seeds`` seeds on ``pool`` with ``teacher``, and its tables.

    Args:
        pool: the benchmark's ``pool=`` config (online: the ``env=`` config).
        teacher: the teacher preset.
        methods: the methods, in table order.
        seeds: seeds ``first_seed``..seeds-1 of each method.
        threshold: the rho a run must exceed (H1: 0.9, H3: 0.85).
        what: the table's title.
        overrides: Hydra overrides of the experiment (its runs get their own directory).
        online: SAC runs of ``python -m pref_torchrl`` instead of the reward benchmark.
        reference: the method the paired tests compare with.
        label: the pool's label in the results, when it is not ``pool`` (``pool=path``).
        also_at: further thresholds, each tabled as ``<name>_at_<threshold>``.
        first_seed: the first seed run (seeds below it belong to another experiment).
        runs: the name of the experiment whose runs directory this one adds seeds to (``None``:
            its own, or the scale's shared one).

    Examples:
        >>> from pathlib import Path
        >>> exp = Experiment("cartpole", "oracle", ("hybrid",), 2, 0.9, "H1", also_at=(0.95,))
        >>> [t for t, _, _ in exp.tables("h1_cartpole")]
        ['h1_cartpole', 'h1_cartpole_at_0.95']
        >>> exp.aggregate_args(Path("out"), "h1_cartpole")[0][:3]
        ['out/runs', '--out', 'out/h1_cartpole']
    """

    pool: str
    teacher: str
    methods: tuple[str, ...]
    seeds: int
    threshold: float
    what: str
    overrides: tuple[str, ...] = ()  # experiments with their own settings get their own runs directory
    online: bool = False  # SAC runs of ``python -m pref_torchrl`` (``pool`` names the env config)
    reference: str = "hybrid"  # the method the paired tests compare with
    label: str | None = None  # the pool's label in the results, when it is not ``pool`` (pool=path)
    also_at: tuple[float, ...] = ()  # further thresholds, tabled as ``<name>_at_<threshold>`` (saturated pools)
    first_seed: int = 0  # more seeds of some methods of another experiment: seeds first_seed..seeds-1
    runs: str | None = None  # that experiment's name: the runs go into its directory, paired with its seeds

    def runs_dir(self, base: Path, name: str) -> Path:
        """Where the experiment's runs sit below a scale's output directory ``base``."""
        name = self.runs or name
        return base / ("runs" if not (self.overrides or self.online) else f"runs_{name}")

    def seed_list(self) -> list[int]:
        """The seeds the experiment runs."""
        return list(range(self.first_seed, self.seeds))

    def tables(self, name: str) -> list[tuple[str, float, str]]:
        """``(table directory name, threshold, title)`` of every table aggregated from the runs."""
        return [(name, self.threshold, self.what),
                *((f"{name}_at_{t:g}", t, f"{self.what}, threshold {t:g}") for t in self.also_at)]

    def aggregate_args(self, base: Path, name: str, seeds: int | None = None) -> list[list[str]]:
        """The ``pref-torchrl-aggregate`` arguments of each of :meth:`tables` (runs below ``base``)."""
        pool = [] if self.online else ["--pool", self.label or self.pool]  # online runs: one env per dir
        return [[str(self.runs_dir(base, name)), "--out", str(base / table), *pool, "--teacher", self.teacher,
                 "--methods", ",".join(self.methods), "--threshold", str(threshold),
                 "--seeds", str(self.seeds if seeds is None else seeds), "--reference", self.reference,
                 "--title", title]
                for table, threshold, title in self.tables(name)]


def _e(pool, teacher, methods, seeds, threshold, what, overrides=(), online=False, reference="hybrid", label=None,
       also_at=(), first_seed=0, runs=None):
    return Experiment(pool, teacher, tuple(methods), seeds, threshold, what, tuple(overrides), online, reference,
                      label, tuple(also_at), first_seed, runs)


# the references run on every pool of the benchmark suite, compared by pref-torchrl-suite
SUITE_METHODS = ["pebble_uniform", "pebble_disagreement", "hybrid", "ranked_insertion"]
# the best of the screened leads (results/suite/README.md), run on every suite pool beside the references: round
# two's best two, round three's best model side (the spread pseudo-labels), the two model-side baselines (REED,
# SURF) and the informed-selection reference (it reads the true returns: a row to read the others against)
SUITE_LEADS = ["bald_pairs", "epig_pairs", "spread_pseudo_labels", "reed", "surf", "informed_oracle"]
#: the candidate pools of the suite (conf/pool/graded_*.yaml); pref-torchrl-screen decides which enter it
#: (results/suite/screen.json), the others are tabled apart as "easy"
SUITE_POOLS = ["graded_cartpole", "graded_pendulum", "graded_door_open", "graded_drawer_open", "graded_button_press",
               "graded_sweep_into", "graded_push", "graded_plate_slide", "graded_faucet_open", "graded_hammer",
               "graded_coffee_push", "graded_pick_place", "graded_peg_insert_side",
               # the upper half of the behaviour (pool.min_return_quantile=0.5) of the pools that failed the screen
               "graded_push_upper", "graded_plate_slide_upper", "graded_peg_insert_side_upper",
               "graded_faucet_open_upper", "graded_drawer_open_upper", "graded_pendulum_upper",
               # higher quantiles of the three asked-for pools that still failed (more episodes where
               # the kept segments would be too few), and the misperceived-goal ladder (pool.kinds)
               "graded_door_open_q80", "graded_drawer_open_q75", "graded_pendulum_q65", "graded_door_open_offset"]


# each lead (a conf/method file) is screened with 5 seeds on 4 suite pools against PEBBLE
# disagreement (whose seeds 0-4 the suite's runs already hold: the same runs directory, paired by seed)
LEADS = ["disagreement_closure", "disagreement_diverse", "insertion_disagreement", "bald_pairs", "epig_pairs",
         "hybrid_balanced",
         # learning from the segments nobody labelled (SURF, REED, the UCB/LCB pseudo-labels spread over the
         # pool), the informed-selection reference (reads the true returns), and the two best model sides
         # together (reed_spread); the SURF combinations reed_surf and spread_surf (conf/method/) are not
         # screened (SURF was the worst model side)
         "informed_oracle", "spread_pseudo_labels", "reed", "surf", "reed_spread"]
LEAD_POOLS = ["graded_cartpole", "graded_sweep_into", "graded_push_upper", "graded_door_open_q80"]
LEAD_SEEDS = 5
# the stability lead: PEBBLE disagreement (falls after its best on 12 of 80 suite runs, at train
# accuracy 1.0) with a smaller learning rate, and with weight decay, on the lead pools
STABILITY = {"lr": "reward_model.lr=0.0003", "wd": "reward_model.weight_decay=0.001"}


# the online table of each task: the bounds, both PEBBLE baselines, the benchmark's best
# (bald_pairs: the suite's highest IQM AUC, tied with disagreement, and the fewest queries to 0.9) and the
# thesis's hybrid; ONLINE_QPA: the policy-aligned options (conf/preset/qpa.yaml's settings), in their own runs
# directory, on the best method online (the hybrid: CartPole's highest normalized IQM of the learners, 0.97 at 5
# seeds when chosen, 0.89 at 10) and on the strongest baseline (PEBBLE disagreement; offline the strongest, online
# at 5 seeds 0.86); bald_pairs, chosen offline, had the lowest normalized AUC of the learners online (5 seeds)
# the agent settings every online table's runs were made with, where today's default differs: the critics as one
# batched product (TorchRL's bits; the default is now each critic on its own, 1.1-1.3x faster but not the same bits),
# so a rerun with resume / skip_done continues those runs instead of starting runs of other settings
ONLINE_RECORDED_WITH = ("agent.critics=batched",)
ONLINE_METHODS = ["true_reward", "no_feedback", "pebble_uniform", "pebble_disagreement", "bald_pairs", "hybrid"]
ONLINE_QPA_METHODS = ["hybrid", "pebble_disagreement"]
# MetaWorld (12-18 min a run here, two at a time): the four (the bounds, the strongest baseline, the benchmark's
# best) and the thesis's hybrid; PEBBLE uniform left out
ONLINE_METAWORLD_METHODS = ["true_reward", "no_feedback", "pebble_disagreement", "bald_pairs", "hybrid"]
ONLINE_METAWORLD_PRESET = "preset=drawer_close_online"
QPA = ("feedback.recent_episodes=10", "agent.recent_share=0.5")
#: the online tasks: the env config and the agent preset sized for it
ONLINE_TASKS = {"cartpole": "preset=cartpole_online", "pendulum": "preset=pendulum_online"}
ONLINE_SEEDS = 5
# where the final scores' p-values decide (the hybrid vs both PEBBLE baselines on CartPole: p 0.10 / 0.24 at
# 5 seeds, the normalized AUC 0.022 / 0.019), seeds 5-9 of those methods join the task's runs
ONLINE_MORE_SEEDS = {"cartpole": ["pebble_uniform", "pebble_disagreement", "hybrid"]}
# where budget 100 does not separate the learners (Pendulum: every learner at 0.99 IQM, every p >= 0.12) a
# smaller budget, in its own runs directory: the first two query sessions only; the bounds ask no query and
# are the task's (the scores table pairs each row with the same method at the task's budget); the thesis's
# hybrid runs before bald_pairs, so a sweep stopped early still holds ours against both baselines
ONLINE_SMALL_BUDGET = {"pendulum": 20}
ONLINE_LEARNERS = ["pebble_uniform", "pebble_disagreement", "hybrid", "bald_pairs"]
# at budget 20 on Pendulum the hybrid held 5/5 seeds at 0.9, each PEBBLE baseline 3/5 (p 0.19-0.40 at 5 seeds):
# seeds 5-9 of those three join the budget's runs
ONLINE_SMALL_BUDGET_MORE_SEEDS = {"pendulum": ["pebble_uniform", "pebble_disagreement", "hybrid"]}
# after the hybrid lost drawer-close (its final reward ordered the failing windows backwards, the star of
# "champion > X" labels: python launch/buffer_ranking.py), the hybrid with SeqRank's sequential
# defender (conf/method/hybrid_sequential.yaml), tried as a probe on drawer-close's seeds 0-2 first (0.00, 0.93,
# 1.00 success over the last three evaluations), then run into each task's runs beside the others
ONLINE_SEQUENTIAL = {"drawer_close": ("online_drawer_close", 5, (ONLINE_METAWORLD_PRESET,)),
                     "pendulum": (f"online_pendulum_b{ONLINE_SMALL_BUDGET['pendulum']}", 10,
                                  (ONLINE_TASKS["pendulum"], f"feedback.budget={ONLINE_SMALL_BUDGET['pendulum']}")),
                     "cartpole": ("online_cartpole", 10, (ONLINE_TASKS["cartpole"],))}


# a pool of our own in the pool format, made by launch/make_pendulum_pool.py under <out>/pools/
PENDULUM = ("pool.path={pools}/pendulum", "pool.label=pendulum")


SCALES: dict[str, dict[str, Experiment]] = {
    "smoke": {  # the test suite's end-to-end check of this script (with tiny --override settings)
        "h1_cartpole": _e("cartpole", "oracle", ["hybrid", "pebble_uniform"], 2, 0.9, "smoke test"),
    },
    "quick": {
        "h1_cartpole": _e("cartpole", "oracle", H1, 10, 0.9, "H1: queries until rho > 0.9"),
        "h1_door_open": _e("door_open", "oracle", H1, 10, 0.9, "H1 on MetaWorld door-open"),
        "h1_door_open_fine": _e("door_open", "oracle", H1, 10, 0.9, "H1 on door-open, rho every 2 queries", FINE),
        "h2_cartpole": _e("cartpole", "oracle", H2, 10, 0.9, "H2: R_aug and its breakdown"),
        "h2_door_open": _e("door_open", "oracle", H2, 10, 0.9, "H2: R_aug and its breakdown"),
        "h3_cartpole": _e("cartpole", "oracle", H3, 20, 0.85, "H3: share of runs with rho > 0.85 in 100 queries"),
        "noise_mistake": _e("cartpole", "mistake", H1, 5, 0.9, "B-Pref mistake teacher (eps 0.1)"),
        "noise_stoc": _e("cartpole", "stoc", H1, 5, 0.9, "B-Pref stoc teacher"),
        "ablations_cartpole": _e("cartpole", "oracle", ABLATIONS, 3, 0.9, "every method and ablation"),
        "sweep_beta_cartpole": _e("cartpole", "oracle", ["hybrid"], 3, 0.9, "hybrid's UCB/LCB width beta",
                                  ("method.beta=2,3,4",)),
        # reliability: the other B-Pref teachers, and the thesis's mitigations of closure spreading mistakes
        "noise_mistake_03": _e("cartpole", "mistake", H1, 3, 0.9, "B-Pref mistake teacher, eps 0.3",
                               ("+teacher.eps_mistake=0.3",)),
        "noise_skip": _e("cartpole", "skip", H1, 1, 0.9, "B-Pref skip teacher"),
        "noise_equal": _e("cartpole", "equal", H1, 1, 0.9, "B-Pref equal teacher"),
        "noise_myopic": _e("cartpole", "myopic", H1, 1, 0.9, "B-Pref myopic teacher"),
        "mitigation_mistake": _e("cartpole", "mistake", ["hybrid"], 3, 0.9,
                                 "closure mitigations under the mistake teacher",
                                 ("graph=hard,soft,depth2,ratings", "+teacher.eps_mistake=0.1,0.3")),
        "reask_mistake": _e("cartpole", "mistake", ["pebble_uniform"], 3, 0.9,
                            "re-asking contradicted answers (PEBBLE, where contradictions occur)",
                            ("graph=hard,reask", "+teacher.eps_mistake=0.3")),
        "online_cartpole": _e("cartpole", "oracle", H1, 1, 0.9, "SAC from preferences, CartPole, 15k frames, 1 seed",
                              online=True),
        "online_door_open_short": _e("door_open", "oracle", H1, 1, 0.9,
                                     "SAC from preferences, door-open, SHORTENED to 6k frames",
                                     ("total_frames=6000", "eval.every=1000"), online=True),
    },
    "feedback": {  # feedback efficiency under the fair protocol, 10 seeds per method and pool
        # the pools that saturate at 0.9 are also tabled at a higher threshold
        **{f"feedback_{pool}": _e(pool, "oracle", FEEDBACK, 10, 0.9, f"feedback efficiency, {pool}",
                                  reference="pebble_uniform", also_at=also_at)
           for pool, also_at in (("cartpole", ()), ("door_open", (0.98,)), ("drawer_open", (0.95,)),
                                 ("button_press", (0.95,)))},
        "feedback_pendulum": _e("path", "oracle", FEEDBACK, 10, 0.9,
                                "feedback efficiency, a Pendulum swing-up pool of our own (pool=path)", PENDULUM,
                                reference="pebble_uniform", label="pendulum", also_at=(0.95,)),
        "ties_first_cartpole": _e("cartpole", "oracle", TIES, 10, 0.9,
                                  "B-Pref's tie rule: an exact tie is answered 'seg_0 wins'", ("teacher.ties=first",),
                                  reference="pebble_uniform"),
        "online_cartpole": _e("cartpole", "oracle", ["ranked_insertion", "hybrid", "pebble_uniform"], 10, 0.9,
                              "SAC from preferences, CartPole (preset cartpole_online)", ("preset=cartpole_online",),
                              online=True, reference="pebble_uniform"),
    },
    "suite": {  # episode-split held-out, graded-skill pools, 10 seeds; pref-torchrl-suite tables them
        f"suite_{pool.removeprefix('graded_')}": _e(pool, "oracle", [*SUITE_METHODS, *SUITE_LEADS], 10, 0.9,
                                                   f"the suite, {pool} (episode split)",
                                                   reference="pebble_disagreement", also_at=(0.95,))
        for pool in SUITE_POOLS} | {
        # budget 200 where 100 does not separate the references while they still climb (docs/suite.md):
        # its own runs directory, never mixed into the suite table's budget-100 runs
        "suite_sweep_into_b200": _e("graded_sweep_into", "oracle", SUITE_METHODS, 10, 0.9,
                                    "the suite, graded_sweep_into (episode split), budget 200", ("budget=200",),
                                    reference="pebble_disagreement", also_at=(0.95,))} | {
        f"lead_{pool.removeprefix('graded_')}": _e(pool, "oracle", [*LEADS, "pebble_disagreement"], LEAD_SEEDS, 0.9,
                                                  f"the suite's leads, {pool} (episode split)",
                                                  reference="pebble_disagreement", also_at=(0.95,))
        for pool in LEAD_POOLS} | {
        f"stability_{key}_{pool.removeprefix('graded_')}": _e(pool, "oracle", ["pebble_disagreement"], LEAD_SEEDS, 0.9,
                                                             f"the stability lead ({override}), {pool}",
                                                             (override,), reference="pebble_disagreement")
        for key, override in STABILITY.items() for pool in LEAD_POOLS},
    "online": {  # SAC from preferences between the bounds; launch/report.py tables their scores
        **{f"online_{task}": _e(task, "oracle", ONLINE_METHODS, ONLINE_SEEDS, 0.9,
                                f"SAC from preferences, {task} ({preset})", (preset,), online=True,
                                reference="pebble_disagreement")
           for task, preset in ONLINE_TASKS.items()},
        # the MetaWorld task: drawer-close (reach's true reward peaked at 5/5 successes at 25,000 frames and fell to
        # 1/5 by 40,000; drawer-close's with 500-step episodes scored 0.53, 0.13, 0.00 on seeds 0-2, with 150-step
        # episodes and alpha_init 0.1, the preset now, 0.93 and 0.87 on seeds 0-1: conf/preset/drawer_close_online.yaml)
        # 5 seeds: with 5 episodes an evaluation's success swings 0 <-> 5/5, and 3 seeds said little
        "online_drawer_close": _e("drawer_close", "oracle", ONLINE_METAWORLD_METHODS, 5, 0.9,
                                  "SAC from preferences, MetaWorld drawer-close (preset drawer_close_online)",
                                  (ONLINE_METAWORLD_PRESET,), online=True, reference="pebble_disagreement"),
        **{f"online_{task}_seeds10": _e(task, "oracle", methods, 10, 0.9,
                                        f"SAC from preferences, {task} ({ONLINE_TASKS[task]}), seeds {ONLINE_SEEDS}-9",
                                        (ONLINE_TASKS[task],), online=True, reference="pebble_disagreement",
                                        first_seed=ONLINE_SEEDS, runs=f"online_{task}")
           for task, methods in ONLINE_MORE_SEEDS.items()},
        **{f"online_{task}_b{budget}": _e(task, "oracle", ONLINE_LEARNERS, ONLINE_SEEDS, 0.9,
                                          f"SAC from preferences, {task} ({ONLINE_TASKS[task]}), budget {budget}",
                                          (ONLINE_TASKS[task], f"feedback.budget={budget}"), online=True,
                                          reference="pebble_disagreement")
           for task, budget in ONLINE_SMALL_BUDGET.items()},
        **{f"online_{task}_b{budget}_seeds10": _e(
            task, "oracle", ONLINE_SMALL_BUDGET_MORE_SEEDS[task], 10, 0.9,
            f"SAC from preferences, {task} ({ONLINE_TASKS[task]}), budget {budget}, seeds {ONLINE_SEEDS}-9",
            (ONLINE_TASKS[task], f"feedback.budget={budget}"), online=True, reference="pebble_disagreement",
            first_seed=ONLINE_SEEDS, runs=f"online_{task}_b{budget}")
           for task, budget in ONLINE_SMALL_BUDGET.items() if task in ONLINE_SMALL_BUDGET_MORE_SEEDS},
        # QPA's options at the task's small budget where it has one: at Pendulum's budget 100 every learner ends
        # at 0.99, leaving QPA nothing to show; the table pairs each row with the same method at that budget
        **{f"online_{task}_qpa": _e(task, "oracle", ONLINE_QPA_METHODS, ONLINE_SEEDS, 0.9,
                                    f"SAC from preferences, {task} ({preset}), QPA's policy-aligned options"
                                    + (f", budget {ONLINE_SMALL_BUDGET[task]}" if task in ONLINE_SMALL_BUDGET else ""),
                                    (preset, *QPA, *([f"feedback.budget={ONLINE_SMALL_BUDGET[task]}"]
                                                     if task in ONLINE_SMALL_BUDGET else [])),
                                    online=True, reference="pebble_disagreement")
           for task, preset in ONLINE_TASKS.items()},
        **{f"{runs}_sequential": _e(task, "oracle", ["hybrid_sequential"], seeds, 0.9,
                                    f"SAC from preferences, {task} ({', '.join(overrides)}), the sequential defender",
                                    overrides, online=True, reference="pebble_disagreement", runs=runs)
           for task, (runs, seeds, overrides) in ONLINE_SEQUENTIAL.items()},
    },
    # the PEBBLE-scale MetaWorld table (B-Pref's button-press settings: 1M frames, 10,000 queries,
    # 3 x 256 SAC), for a machine with a GPU (about 7 h per run on 2 CPU cores); one command:
    # python launch/run_all.py --scale online_gpu --jobs 1
    "online_gpu": {
        "online_button_press_1m": _e("button_press", "oracle", ["true_reward", "no_feedback", "pebble_disagreement",
                                                                "bald_pairs"], 3, 0.9,
                                     "PEBBLE-scale SAC from preferences, button-press (preset pebble_button_press_10k)",
                                     ("preset=pebble_button_press_10k", "device=cuda"), online=True,
                                     reference="pebble_disagreement"),
    },
    "full": {
        "h1_cartpole": _e("cartpole", "oracle", H1, 20, 0.9, "H1: queries until rho > 0.9"),
        "h1_door_open": _e("door_open", "oracle", H1, 20, 0.9, "H1 on MetaWorld door-open"),
        "h1_door_open_fine": _e("door_open", "oracle", H1, 20, 0.9, "H1 on door-open, rho every 2 queries", FINE),
        "h1_drawer_open": _e("drawer_open", "oracle", H1, 20, 0.9, "H1 on MetaWorld drawer-open"),
        "h1_button_press": _e("button_press", "oracle", H1, 20, 0.9, "H1 on MetaWorld button-press"),
        "h2_cartpole": _e("cartpole", "oracle", H2, 20, 0.9, "H2: R_aug and its breakdown"),
        "h2_door_open": _e("door_open", "oracle", H2, 20, 0.9, "H2: R_aug and its breakdown"),
        "h3_cartpole": _e("cartpole", "oracle", H3, 20, 0.85, "H3: share of runs with rho > 0.85 in 100 queries"),
        "noise_mistake": _e("cartpole", "mistake", H1, 20, 0.9, "B-Pref mistake teacher (eps 0.1)"),
        "noise_stoc": _e("cartpole", "stoc", H1, 20, 0.9, "B-Pref stoc teacher"),
        "noise_mistake_door_open": _e("door_open", "mistake", H1, 20, 0.9, "mistake teacher on door-open"),
        "ablations_cartpole": _e("cartpole", "oracle", ABLATIONS, 20, 0.9, "every method and ablation"),
        "ablations_door_open": _e("door_open", "oracle", ABLATIONS, 20, 0.9, "every method and ablation"),
        "sweep_k_cartpole": _e("cartpole", "oracle", ["hybrid"], 20, 0.9, "ensemble size K",
                               ("method.num_members=3,5,7",)),
        "sweep_beta_cartpole": _e("cartpole", "oracle", ["hybrid"], 20, 0.9, "UCB/LCB width beta",
                                  ("method.beta=2,3,4",)),
        "sweep_m_cartpole": _e("cartpole", "oracle", ["hybrid"], 20, 0.9, "candidates per round M",
                               ("num_candidates=20,50,100",)),
        "online_cartpole": _e("cartpole", "oracle", H1, 10, 0.9, "SAC from preferences, CartPole", online=True),
        "online_door_open": _e("door_open", "oracle", H1, 10, 0.9, "PEBBLE-scale SAC, door-open, 10K queries",
                               ("preset=pebble_button_press_10k", "env=door_open"), online=True),
    },
}
FULL_OVERRIDES = ["reward_model.max_steps=300"]  # the full scale trains each update to convergence
#: the scales measured before the suite's episode split held out windows of the candidates' episodes (kept so)
SCALE_OVERRIDES = {"smoke": ["eval_split=window"], "quick": ["eval_split=window"], "feedback": ["eval_split=window"],
                   "full": [*FULL_OVERRIDES, "eval_split=window"], "suite": [], "online": [], "online_gpu": []}
