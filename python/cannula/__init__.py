"""cannula: motion planning for concentric tube robots, from Python.

Scenes are CONTRACT section 3 files (or the same structure as a dict); plans
are CONTRACT section 4 objects as dicts, exactly what ``cannula plan`` and
``cannula batch`` write. Lengths are in the scene's units, rotations in
radians, points are numpy arrays of shape (3,) or (n, 3). See docs/python.md.

Bad input raises :class:`InputError` (a ValueError) whose message names the
file and the key; wrong array shapes raise ValueError. ``plan`` and ``batch``
release the GIL (Python threads plan in parallel) and stop on Ctrl-C
(KeyboardInterrupt) between restarts.
"""

import json
import os

import numpy as np

from . import _cannula
from ._cannula import InputError

__all__ = [
    "InputError",
    "Scene",
    "load_scene",
    "plan",
    "batch",
    "signed_distances",
    "backbone",
    "tip",
    "jacobian",
    "planner_keys",
    "paper_scenes",
]


def planner_keys():
    """The keys a scene's ``planner`` block, and so ``plan``'s overrides, may hold."""
    return list(_cannula.planner_keys())


def _jsonable(value):
    # numpy arrays and scalars in a scene dict, as JSON takes them
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not a JSON value")


class Scene:
    """A checked scene (obstacles are loaded on first use: ``load()``)."""

    def __init__(self, core, document):
        self._core = core
        self._document = document

    @property
    def file(self):
        """The path the scene was read from (or named by, for a dict)."""
        return self._core.file

    name = property(lambda self: self._core.name)
    units = property(lambda self: self._core.units)
    model = property(lambda self: self._core.model, doc="robot.model")
    clearance = property(lambda self: self._core.clearance)
    dof = property(lambda self: self._core.dof, doc="2 * tubes: q = (l_1, theta_1, ...)")
    tube_names = property(lambda self: list(self._core.tube_names))
    obstacle_names = property(lambda self: list(self._core.obstacle_names),
                              doc="the columns of signed_distances")
    target = property(lambda self: self._core.target, doc="the scene's target, (3,), or None")
    targets = property(lambda self: self._core.targets,
                       doc="the targets a batch plans, (n, 3): `targets`, else `target`")

    def to_dict(self):
        """The scene as JSON (a copy)."""
        return json.loads(json.dumps(self._document))

    def load(self):
        """Loads the obstacles and builds what planning needs; returns self."""
        self._core.load()
        return self

    def _overridden(self, overrides):
        # The scene's text with `overrides` merged into its planner block, or
        # None when there are none.
        if not overrides:
            return None
        known = set(_cannula.planner_keys())
        for key in overrides:
            if key not in known:
                raise InputError(f"{self.file}: planner.{key}: unknown planner key "
                                 f"(expected one of {', '.join(sorted(known))})")
        document = dict(self._document)
        block = document.get("planner", {})
        if not isinstance(block, dict):
            block = {}
        document["planner"] = {**block, **overrides}
        return json.dumps(document, default=_jsonable)

    def __repr__(self):
        return f"<cannula.Scene {self.name!r} from {self.file!r}: {self.dof // 2} tubes, " \
               f"{len(self.obstacle_names)} obstacles>"


def load_scene(source, path=None):
    """A scene from a file (str or os.PathLike) or from a dict.

    ``path`` (dicts only) is what messages call the scene and the folder
    relative obstacle files are found in (default ``"<dict>"``: the
    current folder).
    """
    if isinstance(source, dict):
        name = os.fspath(path) if path is not None else "<dict>"
        text = json.dumps(source, default=_jsonable)
        core = _cannula.Scene.from_text(text, name)
        return Scene(core, json.loads(text))
    if not isinstance(source, (str, os.PathLike)):
        raise TypeError(f"load_scene: expected a path or a dict, got {type(source).__name__}")
    core = _cannula.Scene.from_file(os.fspath(source))
    return Scene(core, json.loads(core.text))


def _scene(scene):
    if isinstance(scene, Scene):
        return scene
    return load_scene(scene)


def _target(scene, target):
    if target is None:
        target = scene.target
        if target is None:
            raise InputError(f"{scene.file}: target: missing (give `target` in the scene "
                             "or plan(scene, target))")
    t = np.asarray(target, dtype=float)
    if t.shape != (3,):
        raise ValueError(f"target: expected 3 numbers (x, y, z), got shape {t.shape}")
    return t


def plan(scene, target=None, **planner_overrides):
    """Plans for ``target`` (default: the scene's) as ``cannula plan`` does.

    ``planner_overrides`` are keys of the scene's ``planner`` block
    (CONTRACT section 3: seed, restarts, method, time_limit, ...), applied on
    top of the scene's; an unknown key raises InputError.

    Returns ``(plan, backbone)``: the plan as a dict (CONTRACT section 4,
    the JSON ``cannula plan`` writes) and the planned backbone as an (n, 3)
    array of points at most ``planner.spacing`` apart, base to tip (empty
    when no attempt was made).
    """
    scene = _scene(scene)
    t = _target(scene, target)
    text, points = _cannula.plan(scene._core, t, scene._overridden(planner_overrides))
    return json.loads(text), points


def batch(scenes, targets=None, threads=0, **planner_overrides):
    """Every target of every scene, as ``cannula batch`` plans them.

    ``scenes``: a scene (Scene, path or dict) or a list of them; each plans
    its ``targets`` (else its ``target``), or, for a single scene, the
    (n, 3) ``targets`` given. ``threads``: worker threads (0: one per
    core); the rows do not depend on it. Returns the rows (dicts with
    ``scene``, ``target_index`` and ``job``) in job order: scenes in the
    order given, each scene's targets in order. Like the command line's,
    each row's ``planner`` records the method, seed, time limit and
    max_restarts it was planned with, and which of the last three the call
    overrode.
    """
    single = not isinstance(scenes, (list, tuple))
    scenes = [_scene(s) for s in ([scenes] if single else scenes)]
    if targets is not None:
        if not single:
            raise ValueError("batch: targets= is for a single scene")
        t = np.asarray(targets, dtype=float)
        if t.ndim != 2 or t.shape[1] != 3:
            raise ValueError(f"targets: expected an (n, 3) array, got shape {t.shape}")
        per_scene = [list(t)]
    else:
        per_scene = [list(s.targets) for s in scenes]
        for s, ts in zip(scenes, per_scene):
            if not ts:
                raise InputError(f"{s.file}: targets: the scene has no `target` or `targets`")
    if not isinstance(threads, int) or threads < 0:
        raise ValueError("threads: expected an integer >= 0")
    overridden = [s._overridden(planner_overrides) for s in scenes]
    rows = _cannula.batch([s._core for s in scenes], overridden, per_scene,
                          [s.file for s in scenes], threads, list(planner_overrides))
    return [json.loads(r) for r in rows]


def signed_distances(scene, points):
    """Signed distances (n, m) of an (n, 3) array of points to each of the
    scene's m obstacles (negative inside; columns as ``scene.obstacle_names``)."""
    return _cannula.signed_distances(_scene(scene)._core, points)


def backbone(scene, q, spacing=None):
    """The backbone of configuration q = (l_1, theta_1, ..., l_N, theta_N):
    an (n, 3) array of points at most ``spacing`` (default planner.spacing)
    apart, base to tip."""
    return _cannula.backbone(_scene(scene)._core, q, spacing)


def tip(scene, q):
    """f(q), the tip position, (3,)."""
    return _cannula.tip(_scene(scene)._core, q)


def jacobian(scene, q):
    """d f / d q, the tip's Jacobian, (3, 2N): columns in q's order."""
    return _cannula.jacobian(_scene(scene)._core, q)


def paper_scenes(seed=1, environments=5, targets=100, model="circular"):
    """The paper's protocol as ``cannula generate paper`` writes it: a list
    of (name, scene dict) pairs, "paper-a", ... (scene units cm; the scenes'
    planner.method is "paper" and planner.seed ``seed``). Load one with
    ``load_scene(scene, path=name + ".json")``."""
    if model not in ("circular", "bending"):
        raise ValueError(f'model: expected "circular" or "bending", got {model!r}')
    return [(name, json.loads(text))
            for name, text in _cannula.paper_scenes(seed, environments, targets, model)]
