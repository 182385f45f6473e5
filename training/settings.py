"""The trainer's settings (`hmi train` fixes most of them; the benchmarks' ``--set NAME=VALUE``
compares them on validation parts)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TrainSettings:
    members: int | None = None
    """CNN members; None (with ``rocket_members`` None): :func:`plan_members` decides."""
    max_epochs: int = 90
    """A CNN member's epochs (its cosine schedule's length; early stopping may end it sooner).
    90 instead of 120 (2026-12-25): the budget case's CNNs are two thirds of its training, and
    `hmi train` as a command took 27-33 s with 120 (benchmarks/README.md). On the validation
    parts (seeds 0-2) 120 / 90 gave the Wiimote 0.583 / 0.633 / 0.733 -> 0.592 / 0.633 / 0.733 at
    1 / 2 / 3 takes, BasicMotions 1.000 throughout, the digits 0.914 / 0.960 / 0.970 / 0.967 ->
    0.914 / 0.960 / 0.968 / 0.965 at 1 / 2 / 3 / 5 (one or two takes of about 700), the earable's
    six sessions 1.000 at one and two takes, its streams at two takes (pooled F1) 0.955 -> 0.956 at
    0.7 and 0.898 -> 0.909 at 0.9."""
    patience: int = 30
    lr: float = 3e-3
    weight_decay: float = 1e-2
    width: int = 40
    label_smoothing: float = 0.1
    window_s: float = 3.0
    """The live window (s) of a model of takes alone (trimmed windows)."""
    window_min_s: float = 2.5
    """The shortest fixed window (s); continuous data plans one per dataset (training.train.plan_windows):
    at least the slowest gesture's median duration + 0.8 s. ActRecTut (no durations from takes of
    raw counts: the shortest) gave at 3.0 / 2.5 / 2.0 s 0.961 / 0.959 / 0.976 (person 1) and 0.834
    / 0.849 / 0.848 (person 2) at one take, 0.989 / 0.994 / 0.990 and 0.911 / 0.931 / 0.924 at two,
    0.992 / 0.990 / 0.993 and 0.947 / 0.960 / 0.953 at three, with 13 / 7 / 16 false positives in
    all (validation parts, seeds 0-2, at the model's own threshold): 2.5, the best with no more
    false triggers. The earable streams' and the simulated users' slowest gestures plan 3 s or more
    (unchanged)."""
    window_max_s: float = 3.5
    """The longest: ActRecTut's streams (gestures of 2-8 s) gave 0.97-0.99 at 3-4 s and 0.46-0.62
    at the 8.5 s planned for their slowest gesture (validation, 3 takes); a simulated user's
    slowest gesture plans 3.5 s."""
    hop_s: float = 0.1
    null_per_gesture: float = 1.0
    """Synthetic null examples (partial gestures, stillness) per gesture take."""
    mix_per_take: float = 5.0
    """Examples per gesture take and epoch, drawn anew every epoch: the take performed
    over the user's own recorded rest and activity (needs rest takes or streams)."""
    mix_speed: float = 2.0
    """Those takes performed up to this much slower or quicker (a log-uniform duration factor):
    a person's first takes for the therapist are seldom the pace of the rest of the day."""
    mix_prefix_share: float = 0.2
    """Of those, the share cut mid-swing at the window's end: null examples (a shake's
    first swing is not a flick while the second is under way)."""
    crop_hop_s: float = 1.0
    """A gesture longer than a fixed window is also given as the windows sliding over it, this
    far apart (training.examples.sliding_crops); 0: its centred window only. On ActRecTut's
    validation parts (persons 1 and 2, at 0.7) 0 / 0.5 / 1.0 s gave 0.766 / 0.830 / 0.827 at 1
    take (seeds 0, 1), 0.5 and 1.0 0.944 / 0.947 at 2, 0.963 / 0.966 / 0.969 at 3 (seed 0):
    1.0, level with 0.5 at half the examples."""
    repeats: bool | None = None
    """Re-arm for one gesture done again and again, closer together than a window is long (the
    post-processing's ``rearm_dip``): None decides from the data (on when a stream has a gesture
    following itself within the window), True/False as said (``hmi train --repeats``)."""
    template_weight: float = 0.5
    """Takes alone (trimmed windows): the templates' share of the probabilities (training/templates.py)."""
    template_tau: float = 0.2
    """Their softmax temperature, over each gesture's nearest distance relative to the nearest."""
    templates_per_gesture: int = 3
    """The first this-many takes of each gesture are its templates (3 of 5 were as good as 5)."""
    whole_rockets: int = 2
    """Takes alone: random-convolution members on the whole window beside the templates (training/templates.py)."""
    whole_rocket_examples: int = 256
    """Their heads' examples: the takes augmented to at least this many (0: the takes as they are)."""
    whole_plain: int = 1
    """Beside them, members fitted as MiniRocket is (training.rocket.fit_plain_member): on the takes
    as they are, half the kernels pooled over the valid part, a ridge head."""
    whole_plain_share: float = 0.5
    """Their share of the members' say."""
    whole_plain_scale: float = 5.0
    """Their ridge scores (+1 / -1 targets) times this are their logits."""
    whole_rocket_share: float = 2 / 3
    """Their share of the whole window's say (``template_weight``), the templates' the rest."""
    part_weight_per_left_out: float = 10.0
    """Takes alone, 2 or more takes of a gesture: the whole window's parts (templates, members on
    augmented takes, the one fitted as MiniRocket is) weighed for the person, each part's share
    times exp(this x its share of the takes named right when left out)
    (training.templates.weigh_parts); 0: the shares above for everyone. On the validation parts
    (a /tmp replay of the parts' probabilities and of their takes left out, seeds 0-2; the earable's
    six sessions at 2 takes, seed 0) 0 / 2 / 5 / 10 / 20 / 40 gave the Wiimote 0.589 / 0.600 / 0.600
    / 0.644 / 0.600 / 0.556 at two takes and 0.717 / 0.717 / 0.717 / 0.750 / 0.767 / 0.800 at three,
    BasicMotions 0.979 -> 1.000 at two (1.000 at three and five throughout), the digits 0.956 /
    0.954 / 0.954 / 0.958 / 0.953 / 0.938 at two and 0.970 / 0.964 at three and five within 0.002
    up to 20, the earable 1.000 throughout: 10, no figure below 0's (benchmarks/README.md)."""
    padded_span: float = 1.0
    """Takes alone: the member fitted as MiniRocket is reads the take as recorded over this many
    times the longest training take's seconds, zeros after (``FeatureSpec.padded_s``); 0: the
    whole window resampled, as the templates read it."""
    whole_identity: float = 0.5
    """Takes alone: of the CNN's say for the gestures (all but its rest), the share that goes by the
    whole window's choice among them (training.templates.TemplateBlend); 0: the CNN's own. The
    CNN still decides alone how much is rest. On the validation parts (seeds 0-2 at one take, 0-1
    at 2-5; the same models' probabilities blended anew, a /tmp replay) 0 / 0.25 / 0.5 / 0.75 gave
    BasicMotions 0.917 / 0.981 / 0.981 / 0.972 at one take and 0.950 -> 1.000 at five, the Wiimote
    0.508 / 0.542 / 0.550 / 0.558 at one take, the digits 0.933 / 0.924 / 0.924 / 0.915 at one take
    and 0.960 / 0.974 / 0.966 -> 0.963 / 0.970 / 0.970 at 2 / 3 / 5 at 0.5 (level on the mean),
    four earable sessions at one or two takes (seed 0) the same: 0.5
    (benchmarks/README.md)."""
    own_piece_share: float = 0.5
    """Takes alone: a piece of a take (a null example's partial gesture) that the whole window's
    members give at least this much of its own gesture is not used as 'no gesture'
    (training.templates.own_pieces); 1 or more keeps every piece. Chosen on validation parts
    (digits, BasicMotions, the Wiimote, the earable: benchmarks/README.md)."""
    batch_size: int = 128
    """Examples per optimiser step."""
    rocket_members: int | None = None
    """Random-convolution members (training/rocket.py); None (with ``members`` None): :func:`plan_members`."""
    rocket_draws: int = 3
    """Epochs' draws of examples their heads are trained on, at least (``rocket_draw_performances``)."""
    rocket_draw_performances: int = 10
    """More draws for few takes: as many as give the gesture with the fewest performances the draws
    of this many (training.members.head_draws: 10 draws for one take, 5 for two, 4 for three). On
    ActRecTut's validation parts (persons 1 and 2, seeds 0-2, at 0.95) 3 / 6 / 10 / 20 draws gave
    0.836 / 0.882 / 0.897 / 0.910 at one take with 0 / 1 / 1 / 3 false triggers, 3 / 5 / 6 at two
    takes 0.945 / 0.949 / 0.955 with 8 / 11 / 9; 6 instead of 3 at three and five takes 0.975 /
    0.986 against 0.972 / 0.983, twice the time. 0: ``rocket_draws`` always."""
    rocket_steps: int = 300
    """L-BFGS iterations at most for a head."""
    rocket_decay: float = 0.01
    """The head's L2 penalty (0.001 / 0.01 / 0.1 on ActRecTut's validation parts: 0.01)."""
    rocket_biases: int = 4
    """Biases per kernel (4 as good as 8 there, half the features)."""
    rocket_label_smoothing: float = 0.0
    """Their heads' label smoothing (the CNNs': ``label_smoothing``). Its own, as the member's
    probabilities have their own scale: see training.export.ROCKET_THRESHOLD."""
    rocket_step: float = 0.02
    """The PPV step's width, relative to a kernel's spread of outputs."""
    self_train: bool = False
    """With recordings of ordinary use (``DATASET/unlabelled/``): train again with the gestures and
    rest the first model finds in them (training.selftrain; ``hmi train --self-train``). Asked
    for, not by default: on ActRecTut's validation parts it found far more gestures and made far
    more false positives (mostly look-alike gestures taken for each other)."""
    seed: int = 0
    threads: int = 2
