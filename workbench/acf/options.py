"""Options of the ACF detector, with the names and defaults of Dollár's toolbox.

Each option is documented once, beside its default (``chnsCompute.m``,
``chnsPyramid.m``, ``acfTrain.m`` of Piotr Dollár's Matlab toolbox). Calling
with no options gives the defaults; :func:`dataclasses.asdict` of the options is
written into every model file so a model keeps the options that made it.

References
----------
.. [1] P. Dollár, R. Appel, S. Belongie, P. Perona, "Fast Feature Pyramids for
   Object Detection", IEEE TPAMI 36(8), 2014.
"""

from __future__ import annotations

import difflib
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from workbench.acf.fusion import FUSIONS
from workbench.errors import WorkbenchError

__all__ = ["ChannelOptions", "PyramidOptions", "AcfOptions", "PRIOR_MODES", "options_from_dict"]

#: The three ways of using the room layout (thesis 5.3.2 and ours).
PRIOR_MODES: tuple[str, ...] = ("raw", "overlay", "prior")


@dataclass(frozen=True)
class ChannelOptions:
    """The ten aggregated channels of ``chnsCompute`` (LUV, |grad|, 6 orientations).

    Attributes
    ----------
    shrink : int
        Aggregation block size in pixels (4): channels are block means over
        ``shrink x shrink`` pixels.
    smooth : float
        ``convTri`` radius applied to the LUV image before gradients (1).
    norm_rad : int
        ``convTri`` radius of the gradient-magnitude normalisation (5).
    norm_const : float
        Constant added to the smoothed magnitude in the normalisation (0.005).
    n_orients : int
        Number of orientation bins over [0, pi), hard binning (6).
    """

    shrink: int = 4
    smooth: float = 1.0
    norm_rad: int = 5
    norm_const: float = 0.005
    n_orients: int = 6

    def __post_init__(self) -> None:
        _check(self.shrink in (1, 2, 4, 8), "shrink must be 1, 2, 4 or 8", self.shrink)
        _check(self.smooth >= 0, "smooth must be >= 0", self.smooth)
        _check(self.norm_rad >= 0, "norm_rad must be >= 0", self.norm_rad)
        _check(self.norm_const > 0, "norm_const must be > 0", self.norm_const)
        _check(1 <= self.n_orients <= 12, "n_orients must be in 1..12", self.n_orients)

    @property
    def n_channels(self) -> int:
        """3 LUV + 1 magnitude + ``n_orients`` orientation channels."""
        return 4 + self.n_orients


@dataclass(frozen=True)
class PyramidOptions:
    """The fast feature pyramid of ``chnsPyramid``.

    Attributes
    ----------
    n_per_oct : int
        Scales per octave (8).
    n_oct_up : int
        Octaves computed above the original scale (0); 1 finds objects half the
        model size.
    n_approx : int
        Approximated scales between exact ones (7 = exact at octaves only;
        0 = every scale exact).
    lambdas : tuple of float or None
        Power-law exponents (colour, magnitude, orientations, layout prior) of the
        approximation ``f(I_s) = f(I) s^-lambda``; None = fitted on the training
        images with :func:`~workbench.acf.pyramid.estimate_lambdas` (``chnsScaling``).
    smooth : float
        ``convTri`` radius applied to every scale after aggregation (1).
    """

    n_per_oct: int = 8
    n_oct_up: int = 0
    n_approx: int = 7
    lambdas: tuple[float, ...] | None = None
    smooth: float = 1.0

    def __post_init__(self) -> None:
        _check(self.n_per_oct >= 1, "n_per_oct must be >= 1", self.n_per_oct)
        _check(self.n_oct_up in (0, 1), "n_oct_up must be 0 or 1", self.n_oct_up)
        _check(self.n_approx >= 0, "n_approx must be >= 0", self.n_approx)
        _check(self.smooth >= 0, "smooth must be >= 0", self.smooth)
        if self.lambdas is not None:
            object.__setattr__(self, "lambdas", tuple(float(v) for v in self.lambdas))


@dataclass(frozen=True)
class AcfOptions:
    """Training and detection options of ``acfTrain`` / ``acfDetect``.

    Attributes
    ----------
    channels : ChannelOptions
    pyramid : PyramidOptions
    object_training_size : int or None
        Side of a square of the model's area in pixels (the ``model_ds`` of each
        aspect model has this area); None = from the training boxes of each class
        (the 10th percentile of ``sqrt(w h)``, lowered by ``window_cover``, clipped
        to [20, 48]).
    window_cover : float or None
        With ``object_training_size`` None, shrink a class's windows until this
        fraction of its training boxes can be matched at IoU 0.5 on the unscaled
        image: the side is at most the ``1 - window_cover`` quantile of the boxes'
        ``sqrt(w h)`` / 0.8 (:func:`~workbench.acf.shapes.shape_specs`); e.g. 0.98.
        None (default) = the 10th percentile only. Rendered signs, whose windows
        (36 px) are larger than 4 of 45 missed test signs: sign AP 0.788 -> 0.721
        with 0.98 at 250 training scenes, within the seed spread (docs/acf.md,
        "Recall of signs and text plates"), so off.
    model_ds : tuple (h, w) or None
        Fix one model size in pixels for every class (then ``n_shapes`` = 1).
    model_ds_pad_frac : float
        Context around the object on each side as a fraction of ``model_ds``
        (``model_ds_pad`` = ``model_ds`` + 2 * frac * ``model_ds``, rounded up to
        ``shrink``); the toolbox's pedestrian model is 100x41 in 128x64 (0.14).
    n_shapes : int or None
        Aspect-ratio models per class, clustered (k-means on log w/h) from the
        training boxes; None = 1 to 6 from the spread of the aspects (neighbouring
        models at most 1.5x apart, :func:`~workbench.acf.shapes.cluster_aspects`).
    min_shape_boxes : int
        At most one aspect model per this many training boxes of a class (8), so
        that a class with few boxes can get fewer models with more positives each
        (20 gives rendered signs 3 models instead of 5: not measurably better).
    shape_share : float
        A training box is a positive of every aspect model of its class whose
        aspect is within this factor of the box's (1.5; the box is reshaped to the
        model's aspect, same centre and area); 1 = only the nearest model. With
        finely spaced aspect models each model would otherwise see a few boxes only.
    stride : int
        Window step in pixels (4), a multiple of ``shrink``.
    casc_thr : float
        Constant soft-cascade threshold (-1).
    casc_cal : float
        Added to every leaf after training (``acfModify`` ``cascCal``, 0.005).
    casc_recall : float or None
        Fit a rejection trace per aspect model after training by multiple-instance
        pruning (:mod:`workbench.acf.cascade`): the threshold after each tree is
        lowered below ``casc_thr`` just enough that this fraction of the training
        boxes keeps a window of the pyramid alive (0.98: rendered doors AP 0.874 ->
        0.909, docs/acf.md); None = the toolbox's constant ``casc_thr`` only.
    casc_margin : float
        Subtracted from the fitted rejection traces at detection (0 = the trace as
        fitted; models without a trace are unaffected): the trace is fitted on the
        training boxes, which are positives of the trees, and test objects dip
        lower. Rendered signs at 500 training scenes: 4 of 10 missed test signs had
        a final score 2-8 but fell under the trace by 3.7-7.8; margin 8 gives sign
        AP 0.774 -> 0.867 (max recall 0.778 -> 0.889), doors 0.910 -> 0.920, but
        background windows live longer: 0.19x -> 0.44x HOG (text + sign), 0.18x ->
        0.51x (doors); margin 4: sign 0.814 at 0.24x, doors 0.909 at 0.35x. So 0 by
        default (the speed target); choose it per use with
        ``detector.with_options(casc_margin=M)`` (docs/acf.md, "Recall of signs and
        text plates").
    n_weak : tuple of int
        Weak learners per training stage (32, 128, 512, 2048); one stage each,
        with hard-negative mining between stages.
    n_pos : int or None
        Maximum positives per model (None = all).
    n_neg : int
        Negatives sampled or mined per stage and model (5000).
    n_acc_neg : int
        Maximum negatives accumulated over stages (10000).
    n_per_neg : int
        Maximum negatives per image per stage (25).
    tree_depth : int
        Depth of the decision trees (2, the toolbox's ``pTree.maxDepth`` for INRIA;
        1-6). Deeper trees (the toolbox's Caltech detectors use 4-5 with tens of
        thousands of negatives) combine more features per weak learner; below the
        second level a node splits only when it holds 1 % of the weight
        (``minWeight``). Depth 2 scans with the breadth-first kernel, other depths
        depth first.
    frac_ftrs : float
        Fraction of features tried at each tree node (1/16, the setting of the
        toolbox's ``acfDemoInria``; 1 = ``binaryTreeTrain``'s default). Regularises
        and speeds training 16x.
    n_bins : int
        Quantisation bins of the features (256).
    flip : bool
        Add mirrored positives (True).
    n_jitter : int
        Extra positives per box with the box shifted and scaled at random (4);
        with the few hundred boxes of real sets this matters more than the trees.
        12 helps small training sets (300 rendered scenes: doors AP 0.910 -> 0.927
        and 0.895 -> 0.915 for two seeds, signs 0.764 -> 0.792; real doors 3-fold
        0.128 -> 0.140) but is neutral at the thesis's 500-900 scenes (doors 0.925 ->
        0.929, partial 0.846 -> 0.843, signs 0.774 -> 0.764) and trains up to ~1.7x
        longer (docs/acf.md, "Sixth session"), so the default stays 4.
    jitter : float
        Jitter amplitude as a fraction of the box size (0.05).
    photometric : float
        Photometric augmentation of the jittered positives (0 = off, the default and
        the toolbox's behaviour): each of the ``n_jitter`` crops gets a random
        contrast ``exp(U(-a, a))``, brightness ``U(-a, a) * 128`` and per-channel colour
        gains ``exp(U(-a/2, a/2))`` with ``a = photometric``, the usual augmentation of
        CNN detectors (Krizhevsky et al. 2012; Redmon et al. 2016) applied to ACF's
        positives, for real photos whose exposure and white balance vary.
    photometric_classes : tuple of str or None
        The classes whose positives get ``photometric`` (None, the default: every
        class). Exit signs over new walks gain from it (5 folds grouped by walk,
        ``prior``, 12 jitters, 0.3: 0.832 -> 0.893 and 0.810 -> 0.931 for seeds 0 and 1)
        where it was mixed on real doors (docs/acf.md, "Twenty-second session"), so a
        door / text / sign detector for photos takes ``("sign",)``; the other
        classes' crops get no photometric change (their trees may still differ: the
        hard-negative mining of all classes draws from one random stream).
    jitter_shear : float
        Slant augmentation of the jittered positives (0 = off, the default): each
        of the ``n_jitter`` crops gets its object mapped onto a parallelogram whose
        top edge falls by ``U(-a, a)`` of the window height from one side to the
        other (``a = jitter_shear``), as a plate or sign on a wall seen at an angle
        fills its box; e.g. 0.3. Not measurably better on rendered signs
        (docs/acf.md, "Recall of signs and text plates").
    jitter_rotate : float
        In-plane rotation of the jittered positives, in degrees (0 = off, the
        default): each of the ``n_jitter`` crops is the image turned by ``U(-a, a)``
        about the box centre, its box the axis-aligned box around the turned one
        (how such boxes are labelled), for cameras that roll, as a hand-held phone
        or a robot on a ramp does; e.g. 45.
    min_box_px : float
        Boxes with width or height under this are skipped (8), with a warning.
    nms_overlap : float
        Greedy NMS suppression overlap, intersection over the smaller area (0.65).
    max_detections : int
        Maximum boxes returned per class and image after NMS (100).
    auto_upsample : bool
        Train and detect with one upsampled octave (``pyramid.n_oct_up`` = 1) when
        more than 10 % of a class's training boxes are under 0.8x the size of their
        model window (True): small text plates at 320 x 240 are otherwise never
        found. Off, or with ``n_oct_up`` already 1, the pyramid options are kept.
    gate : bool
        In ``prior`` mode, drop or down-weight (``gate_factor``) windows where the
        class cannot be (:func:`~workbench.acf.prior.gate_mask`) (True); False keeps
        only the confidence channels, to measure what the gating adds.
    gate_factor : float
        With ``gate``: the confidence of a window outside the gate is multiplied by
        this instead of the window being dropped (0: dropped, the hard gate of the
        first sessions; 1: no gate). The soft gate (0.25) keeps a strong detection
        that a wrong layout put off the wall, while weak ones fall behind those the
        layout allows. Recovered layouts, ``prior``, hard -> 0.25: rendered doors
        fully visible 0.955 -> 0.969 (gate off 0.972), partially visible 0.862 ->
        0.868 (0.878); real doors, 3 folds, the shipped recipe 0.284 -> 0.290 (gate
        off 0.282); 0.1, 0.25 and 0.5 scored alike (docs/acf.md, "Twenty-third
        session"). A detection-time option; model files from before it load with 0.
    vp_lines : bool
        In ``prior`` mode, three more channels: the line segments of each vanishing
        direction (vertical, lateral, depth) drawn 2 px wide
        (:func:`workbench.acf.prior.line_channels`; Hedau's first step, lines and
        vanishing points) (True). A door is two vertical lines and a lintel toward a
        horizontal vanishing point whatever its colour or texture. Real doors, 3-fold,
        ``prior``: AP 0.203 -> 0.258, with ``n_jitter`` 12 0.217 -> 0.278, every fold
        up; rendered doors neutral (docs/acf.md, "Seventh session"). Costs one line
        detection and vanishing-point estimate per image (~0.1-0.3 s at 640 px). The
        other modes ignore it (a ``raw`` or ``overlay`` model is saved with False), so
        one set of options serves every mode of a reproduction; model files from
        before the option load with False.
    n_ensemble : int
        Boosted classifiers trained per aspect model, each with its own random
        stream (seeds ``rng``, ``rng + 1``, ...: its own feature subsets, jitter and
        negatives) and fused at detection by ``ensemble_fusion``
        (1 = one, the toolbox's). With the few hundred boxes of a real set one
        training's trees depend much on its seed, and the pooled members average that
        out: real doors, 3-fold, ``prior``, ``n_jitter`` 12, three members AP 0.271 /
        0.161 / 0.430 (mean 0.287) against 0.259 / 0.159 / 0.416, 0.208 / 0.133 /
        0.414 and 0.245 / 0.146 / 0.353 for the seeds alone (mean 0.259): above every
        member in every fold (docs/acf.md, "Ninth session"). Costs ``n_ensemble``
        times the training and the window scan; at detection the channels, pyramid
        and layout are computed once. Not with LDCF ``filters`` (each training learns
        its own).
    ensemble_fusion : {"pool", "mean"}
        How an ensemble's members (``n_ensemble`` > 1) make one set of boxes at
        detection (:mod:`workbench.acf.fusion`): ``pool`` runs NMS over every member's
        windows, so a box has the confidence of the best window of any member;
        ``mean`` (default) runs each member's NMS, then scores each box by the mean
        over the members of their best overlapping confidence (IoU >= 0.5; 0 where a
        member has none) and runs NMS over those. Three members, pool -> mean: real
        doors, 3 folds, 0.284 -> 0.293 (every fold up); exit signs over walks with
        the photometric jitter 0.890 -> 0.898, without it 0.863 -> 0.854 (fold 0, a
        sign one member finds, 0.70 -> 0.59) (docs/acf.md, "Twenty-third session").
        A detection-time option; with one member both are the same. Model files from
        before the option load with ``pool``.
    wall_views : bool
        In ``prior`` mode, detect also in a view of each wall the image shows
        obliquely: the image re-projected for a camera turned to face that wall, by
        the layout's faces and the vanishing points of the line channels
        (:mod:`workbench.acf.wall_views`); the boxes are mapped back and pooled by
        NMS. Doors on side walls are rectangles there again. A detection-time option
        (False): on real doors, 3-fold, four detectors of the recipe rose by +0.010 to
        +0.019 AP (e.g. 0.278 -> 0.289; at ``casc_thr`` -10 0.295 -> 0.308), maximum
        recall up in every fold; on rendered doors -0.009 (docs/acf.md, "Eleventh
        session"). Costs a detection per oblique wall (0.01-0.17 s more per photo
        there). Model files from before the option load with False.
    wall_view_classes : tuple of str or None
        With ``wall_views``: the classes detected in the views (None, the default: every
        class). On rendered scenes the views raise text plates and signs (the
        reproduction's text + sign ``prior`` detector 0.822 -> 0.861) and lower doors
        (0.942 -> 0.934 fully, 0.822 -> 0.795 partially visible), so a door / text /
        sign detector for rendered scenes would take ``("text", "sign")``
        (docs/acf.md, "Twelfth session: wall views and the cascade margin").
    thin_stretch : float or None
        Train thin-object models too: aspect models for the boxes with w/h below
        ``thin_aspect`` (doors seen nearly edge-on), trained and scanned on the
        image stretched horizontally by this factor, so that such a door is this
        many times more cells across (:mod:`workbench.acf.thin`; e.g. 3). None
        (default): none. Costs a training on the images of ``thin_images`` stretched
        ``thin_stretch`` times, and at detection a pyramid of the stretched image. Rendered
        fully visible doors at the thesis's size (900 / 300 scenes, ``raw``): AP 0.925
        -> 0.969, LAMR 0.126 -> 0.066 (with ``thin_images`` "all" and five aspect models;
        0.967 and 63 s of training with the defaults below); real doors: no gain
        (docs/acf.md, "Eleventh session: thin-object models on the stretched image").
    thin_aspect : float
        The w/h below which a box trains the thin-object models (0.2).
    thin_images : {"thin", "all"}
        The training images the thin-object models train and mine negatives on:
        ``"thin"`` (default), only the images holding a thin box of the class; ``"all"``,
        every training image. Rendered fully visible doors at the thesis's size hold
        thin doors in 260 of 900 images: ``"thin"`` trained in 99 s at AP 0.964,
        ``"all"`` in 343 s (eleventh session, on a loaded machine) at 0.969
        (docs/acf.md, "Twelfth session").
    thin_shapes : int or None
        Aspect models of the thin-object models per class (2). Their boxes span a narrow
        range of aspects (w/h 0.04-0.2, three times that once stretched): on the
        rendered doors above 2 models train in 63 s at AP 0.967, the 5 of the detector's
        own rule (``n_shapes`` None) in 99 s at 0.964. None: ``n_shapes``'s rule.
    filters : (w_filter, n_filter) or None
        Locally decorrelated channel features (LDCF, Nam, Dollár and Han, NIPS 2014;
        ``acfTrain``'s ``filters = [wFilter nFilter]``, e.g. (5, 4)): before stage 0,
        ``n_filter`` filters of ``w_filter x w_filter`` cells are learned per channel
        from the positives (the leading eigenvectors of the channel's patch
        covariance, :mod:`workbench.acf.ldcf`); every channel is then convolved with
        them and downsampled by 2, so the channels grow ``n_filter``-fold, the
        effective shrink doubles (a 4 px ``stride`` becomes one 8 px cell) and the
        windows are multiples of ``2 * shrink``. None (default) = plain ACF.
    """

    channels: ChannelOptions = field(default_factory=ChannelOptions)
    pyramid: PyramidOptions = field(default_factory=PyramidOptions)
    object_training_size: int | None = None
    window_cover: float | None = None
    model_ds: tuple[int, int] | None = None
    model_ds_pad_frac: float = 0.15
    n_shapes: int | None = None
    shape_share: float = 1.5
    min_shape_boxes: int = 8
    stride: int = 4
    casc_thr: float = -1.0
    casc_cal: float = 0.005
    casc_recall: float | None = 0.98
    casc_margin: float = 0.0
    n_weak: tuple[int, ...] = (32, 128, 512, 2048)
    n_pos: int | None = None
    n_neg: int = 5000
    n_acc_neg: int = 10000
    n_per_neg: int = 25
    tree_depth: int = 2
    frac_ftrs: float = 0.0625
    n_bins: int = 256
    flip: bool = True
    n_jitter: int = 4
    jitter: float = 0.05
    photometric: float = 0.0
    photometric_classes: tuple[str, ...] | None = None
    jitter_shear: float = 0.0
    jitter_rotate: float = 0.0
    min_box_px: float = 8.0
    nms_overlap: float = 0.65
    max_detections: int = 100
    auto_upsample: bool = True
    gate: bool = True
    gate_factor: float = 0.25
    filters: tuple[int, int] | None = None
    vp_lines: bool = True
    n_ensemble: int = 1
    ensemble_fusion: str = "mean"
    wall_views: bool = False
    wall_view_classes: tuple[str, ...] | None = None
    thin_stretch: float | None = None
    thin_aspect: float = 0.2
    thin_images: str = "thin"
    thin_shapes: int | None = 2

    def __post_init__(self) -> None:
        object.__setattr__(self, "n_weak", tuple(int(v) for v in self.n_weak))
        if self.filters is not None:
            _check_filters(self.filters)
            object.__setattr__(self, "filters", tuple(int(v) for v in self.filters))
        if self.model_ds is not None:
            object.__setattr__(self, "model_ds", tuple(int(v) for v in self.model_ds))
            _check(len(self.model_ds) == 2 and min(self.model_ds) >= 2 * self.channels.shrink,
                   "model_ds must be (h, w) with both >= 2 * shrink", self.model_ds)
        _check(len(self.n_weak) >= 1 and min(self.n_weak) >= 1,
               "n_weak must be a non-empty tuple of positive counts", self.n_weak)
        _check(self.stride % self.channels.shrink == 0 and self.stride > 0,
               "stride must be a positive multiple of shrink", self.stride)
        _check(self.object_training_size is None or self.object_training_size >= 8,
               "object_training_size must be >= 8 pixels", self.object_training_size)
        _check(self.window_cover is None or 0 < self.window_cover < 1,
               "window_cover must be None or in (0, 1)", self.window_cover)
        _check(self.n_shapes is None or 1 <= self.n_shapes <= 8, "n_shapes must be in 1..8",
               self.n_shapes)
        _check(self.min_shape_boxes >= 1, "min_shape_boxes must be >= 1",
               self.min_shape_boxes)
        _check(self.shape_share >= 1, "shape_share must be >= 1", self.shape_share)
        _check(isinstance(self.vp_lines, bool), "vp_lines must be true or false",
               self.vp_lines)
        _check(isinstance(self.wall_views, bool), "wall_views must be true or false",
               self.wall_views)
        for name in ("wall_view_classes", "photometric_classes"):
            classes = getattr(self, name)
            if classes is not None:  # a tuple of class names, as JSON gives a list
                object.__setattr__(self, name, tuple(str(c) for c in classes))
                _check(len(classes) > 0,
                       f"{name} must be None or a non-empty list of class names",
                       getattr(self, name))
        _check(self.thin_stretch is None or (isinstance(self.thin_stretch, (int, float))
                                             and 1 < self.thin_stretch <= 8),
               "thin_stretch must be None or a number in (1, 8]", self.thin_stretch)
        _check(isinstance(self.thin_aspect, (int, float)) and 0 < self.thin_aspect <= 1,
               "thin_aspect must be in (0, 1]", self.thin_aspect)
        _check(self.thin_images in ("thin", "all"), "thin_images must be 'thin' or 'all'",
               self.thin_images)
        _check(self.thin_shapes is None or (isinstance(self.thin_shapes, int)
                                            and 1 <= self.thin_shapes <= 8),
               "thin_shapes must be None or an integer in 1..8", self.thin_shapes)
        _check(isinstance(self.n_ensemble, int) and 1 <= self.n_ensemble <= 16,
               "n_ensemble must be an integer in 1..16", self.n_ensemble)
        _check(isinstance(self.gate_factor, (int, float)) and 0 <= self.gate_factor <= 1,
               "gate_factor must be a number in [0, 1]", self.gate_factor)
        _check(self.ensemble_fusion in FUSIONS,
               "ensemble_fusion must be 'pool' or 'mean'", self.ensemble_fusion)
        _check(self.n_ensemble == 1 or self.filters is None,
               "n_ensemble > 1 needs filters None: each LDCF training learns its own filters",
               (self.n_ensemble, self.filters))
        _check(1 <= self.tree_depth <= 6, "tree_depth must be in 1..6", self.tree_depth)
        _check(0 < self.frac_ftrs <= 1, "frac_ftrs must be in (0, 1]", self.frac_ftrs)
        _check(self.n_jitter >= 0 and 0 <= self.jitter < 0.5,
               "n_jitter must be >= 0 and jitter in [0, 0.5)", (self.n_jitter, self.jitter))
        _check(0 <= self.jitter_shear < 0.9, "jitter_shear must be in [0, 0.9)",
               self.jitter_shear)
        _check(0 <= self.jitter_rotate <= 180, "jitter_rotate must be in [0, 180] degrees",
               self.jitter_rotate)
        _check(0 <= self.photometric <= 1, "photometric must be in [0, 1]", self.photometric)
        _check(2 <= self.n_bins <= 256, "n_bins must be in 2..256", self.n_bins)
        _check(self.n_neg >= 1 and self.n_acc_neg >= self.n_neg,
               "n_neg must be >= 1 and n_acc_neg >= n_neg", (self.n_neg, self.n_acc_neg))
        _check(self.casc_recall is None or 0 < self.casc_recall <= 1,
               "casc_recall must be None or in (0, 1]", self.casc_recall)
        _check(self.casc_margin >= 0, "casc_margin must be >= 0", self.casc_margin)
        _check(0 < self.nms_overlap <= 1, "nms_overlap must be in (0, 1]", self.nms_overlap)
        _check(self.model_ds_pad_frac >= 0, "model_ds_pad_frac must be >= 0",
               self.model_ds_pad_frac)

    @classmethod
    def from_matlab(
        cls,
        *,
        num_stages: int = 3,
        object_training_size: int | tuple[int, int] | None = None,
        negative_samples_factor: float = 5.0,
        max_weak_learners: int = 2048,
        n_pos: int | None = None,
        **kwargs: Any,
    ) -> AcfOptions:
        """Options from MATLAB's ``trainACFObjectDetector`` names.

        ``num_stages`` stages whose weak-learner counts grow by 4 up to
        ``max_weak_learners``; ``negative_samples_factor`` x the number of
        positives (``n_pos``, default 1000) negatives per stage; a tuple
        ``object_training_size`` (h, w) fixes ``model_ds``.

        Examples
        --------
        >>> AcfOptions.from_matlab(num_stages=3, max_weak_learners=2048).n_weak
        (128, 512, 2048)
        """
        _check(num_stages >= 1, "num_stages must be >= 1", num_stages)
        n_weak = tuple(max(1, max_weak_learners // 4 ** (num_stages - 1 - i))
                       for i in range(num_stages))
        n_neg = int(round(negative_samples_factor * (n_pos or 1000)))
        extra: dict[str, Any] = {"n_weak": n_weak, "n_neg": n_neg, "n_acc_neg": 2 * n_neg,
                                 "n_pos": n_pos}
        if isinstance(object_training_size, tuple | list):
            extra["model_ds"] = tuple(object_training_size)
        elif object_training_size is not None:
            extra["object_training_size"] = int(object_training_size)
        extra.update(kwargs)
        return cls(**extra)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict (``dataclasses.asdict``)."""
        return asdict(self)


def options_from_dict(data: dict[str, Any], *, path: str | None = None) -> AcfOptions:
    """Rebuild :class:`AcfOptions` from :meth:`AcfOptions.to_dict`; unknown keys are errors."""
    data = dict(data)
    data.setdefault("casc_recall", None)  # files from before the option have no traces
    data.setdefault("casc_margin", 0.0)  # files from before the option: the trace as fitted
    data.setdefault("window_cover", None)  # files from before the option: 10th percentile
    data.setdefault("vp_lines", False)  # files from before the option: no line channels
    data.setdefault("wall_views", False)  # files from before the option: the image only
    data.setdefault("wall_view_classes", None)  # ... and then every class in the views
    data.setdefault("photometric_classes", None)  # files from before the option: every class
    data.setdefault("gate_factor", 0.0)  # files from before the option: the hard gate
    data.setdefault("ensemble_fusion", "pool")  # files from before the option: pooled NMS
    data.setdefault("thin_stretch", None)  # files from before the option: no thin models
    data.setdefault("thin_aspect", 0.2)
    data.setdefault("thin_images", "all")  # files from before the option trained on all
    data.setdefault("thin_shapes", None)  # ... with n_shapes's rule
    ch = _build(ChannelOptions, data.pop("channels", {}) or {}, path)
    py = dict(data.pop("pyramid", {}) or {})
    if py.get("lambdas") is not None:
        py["lambdas"] = tuple(py["lambdas"])
    py_o = _build(PyramidOptions, py, path)
    for key in ("n_weak", "model_ds", "filters"):
        if data.get(key) is not None:
            data[key] = tuple(data[key])
    return _build(AcfOptions, {**data, "channels": ch, "pyramid": py_o}, path)


def _build(cls, data: dict[str, Any], path: str | None):
    names = {f.name for f in fields(cls)}
    for key in data:
        if key not in names:
            hint = difflib.get_close_matches(key, names, n=1)
            more = f"; did you mean {hint[0]!r}?" if hint else ""
            raise WorkbenchError(f"unknown {cls.__name__} option {key!r}{more}", path=path)
    return cls(**data)


def _check_filters(value: Any) -> None:
    """``filters`` must be (w_filter odd >= 1, n_filter in 1..w_filter**2)."""
    msg = ("filters must be (w_filter, n_filter) with w_filter odd >= 1 and n_filter in "
           "1..w_filter**2, e.g. (5, 4), or None")
    try:
        w, n = value
        ok = (float(w) == int(w) and float(n) == int(n) and not isinstance(w, bool)
              and not isinstance(n, bool))
        w, n = int(w), int(n)
    except (TypeError, ValueError):
        raise WorkbenchError(f"{msg}, got {value!r}") from None
    _check(ok and w >= 1 and w % 2 == 1 and 1 <= n <= w * w, msg, value)


def _check(ok: bool, message: str, value: Any) -> None:
    if not ok:
        raise WorkbenchError(f"{message}, got {value!r}")
