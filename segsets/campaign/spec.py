"""The campaign spec: TOML in, a validated :class:`CampaignSpec` out (see :mod:`segsets.campaign`).

Every key is checked (:func:`segsets._validate.check_keys`), every axis's count is known
before its values are made, and the spec hash is streamed over the e0 points, so a spec
costs the memory of its axes, not of its cells.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import math
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from segsets._validate import as_choice, as_int, check_keys
from segsets.campaign.axes import _AXES, CampaignError, _num, _span, axis_values
from segsets.campaign.cells import _KINDS, Cell, CellContext, _Cells, _GridPoints, _index

__all__ = ["MAX_CELLS", "STORE_FORMAT", "CampaignSpec", "load_spec", "parse_spec"]

STORE_FORMAT = "segsets-campaign/1"

#: The most cells a spec may have unless the caller raises it (``cell_limit``, ``--cell-limit``).
MAX_CELLS = 100_000


@dataclass(frozen=True, eq=False)
class CampaignSpec:
    """A validated campaign spec (see the module docstring for the TOML schema).

    Attributes
    ----------
    name : str
        ``campaign.name`` (default: the file's stem).
    source : str
        Where the spec came from (its path), for messages.
    formation_path : Path
        The formation file, resolved relative to the spec.
    formation_text : str
        Its text, as the cells receive it.
    formation : Formation
        It parsed (:func:`segsets.formation.load_formation`).
    kind : str
        The cell kind.
    robot : int or None
        ``campaign.robot``.
    seed : int
        ``campaign.seed`` (seeds an e0 sample).
    options : tuple of (name, value)
        The kind's options, defaults filled in.
    axes : tuple of (name, values)
        The scalar axes in sweep order (outermost first); e0 is innermost.
    e0_points : sequence of (x, y)
        The initial errors, in order (grid: ``ix``-major). For a grid this is a lazy
        sequence (each point made when indexed), so its memory is that of the two axes.
    e0_mode : str
        ``"grid"``, ``"sample"``, ``"points"`` or ``"default"`` (the robot's own e0).
    e0_grid : tuple of (xs, ys) or None
        The grid coordinates for a grid sweep.
    heatmap : str or None
        The result field drawn over an e0 grid.
    spec_hash : str
        SHA-256 of everything that determines the results: kind, robot, options, the
        formation's parsed content, the axes' values and the e0 points (the canonical JSON
        of :attr:`normalised` with ``e0`` as the list of every point, hashed as a stream).
    normalised : mapping
        The spec as written to the store's header: ``e0`` is described (mode, count, the
        grid or sample parameters, the SHA-256 of the point list), never listed.
    """

    name: str
    source: str
    formation_path: Path
    formation_text: str
    formation: Any
    kind: str
    robot: int | None
    seed: int
    options: tuple[tuple[str, Any], ...]
    axes: tuple[tuple[str, tuple], ...]
    e0_mode: str
    e0_points: Sequence[tuple[float, float]]
    e0_grid: tuple[tuple[float, ...], tuple[float, ...]] | None
    heatmap: str | None
    spec_hash: str
    normalised: Mapping[str, Any] = field(repr=False)

    @property
    def n_cells(self) -> int:
        return self.n_slices * len(self.e0_points)

    @property
    def n_slices(self) -> int:
        return math.prod(len(v) for _, v in self.axes)

    @property
    def context(self) -> CellContext:
        return CellContext(self.formation_text, str(self.formation_path), self.robot, self.options)

    @functools.cached_property
    def _cells(self) -> _Cells:
        return _Cells(self)

    def cells(self) -> Sequence[Cell]:
        """Every cell in campaign order (other axes outer, e0 inner), as a lazy sequence.

        ``len``, indexing and iteration make each :class:`Cell` from its index on demand
        (:meth:`cell`); nothing is stored.
        """
        return self._cells

    def cell(self, index: int) -> Cell:
        """The cell of campaign index ``index`` (negative counts from the end)."""
        n_e0 = len(self.e0_points)
        i = _index(index, self.n_cells, "cell")
        s, j = divmod(i, n_e0)
        params: dict[str, Any] = {}
        if self.robot is not None:
            params["robot"] = self.robot
        params["e0"] = list(self.e0_points[j])
        params.update(self.slice_params(s))
        gi = divmod(j, len(self.e0_grid[1])) if self.e0_grid is not None else None
        return Cell(i, MappingProxyType(params), s, gi)

    def slice_params(self, s: int) -> dict[str, Any]:
        """The non-e0 axis values of slice ``s`` (mixed radix, the last axis fastest)."""
        s = _index(s, self.n_slices, "slice")
        digits = []
        for name, vals in reversed(self.axes):
            s, k = divmod(s, len(vals))
            digits.append((name, vals[k]))
        return dict(reversed(digits))


_SPEC_TOP = {"campaign", "axes", "options"}
_CAMPAIGN_KEYS = {"name", "formation", "kind", "robot", "seed", "heatmap"}


def _check_cell_limit(cell_limit: Any) -> int | None:
    if cell_limit is None:
        return None
    return as_int("cell_limit", cell_limit, low=1, error=CampaignError)


def load_spec(path: str | Path, *, cell_limit: int | None = MAX_CELLS) -> CampaignSpec:
    """Read and validate a campaign spec TOML file (the formation path is relative to it).

    ``cell_limit`` (default :data:`MAX_CELLS`; ``None`` for none) refuses a spec of more
    cells, before any of them is made (see "Limits" in the module docstring).

    Raises
    ------
    CampaignError
        One line naming the file and the key that is wrong.
    """
    from segsets.formation import read_toml

    limit = _check_cell_limit(cell_limit)
    p = Path(path)
    return parse_spec(
        read_toml(p, CampaignError, "campaign spec"),
        base_dir=p.parent,
        source=str(p),
        cell_limit=limit,
    )


def parse_spec(
    data: Mapping[str, Any],
    *,
    base_dir: str | Path = ".",
    source: str = "<spec>",
    cell_limit: int | None = MAX_CELLS,
) -> CampaignSpec:
    """Validate a parsed campaign spec (a dict as from :mod:`tomllib`; see the module docstring).

    Parameters
    ----------
    data : mapping
        The TOML document, parsed.
    base_dir : path, keyword-only
        ``campaign.formation`` is resolved relative to it.
    source : str, keyword-only
        Where ``data`` came from; every message starts with it.
    cell_limit : int or None, keyword-only
        A spec of more cells (``None``: no limit) is refused from the axes' counts alone,
        before any value or cell is made.

    Returns
    -------
    CampaignSpec

    Raises
    ------
    CampaignError
        One line naming ``source`` and the key that is wrong.
    """
    cell_limit = _check_cell_limit(cell_limit)
    from segsets.formation import FormationError, load_formation

    src = source
    if not isinstance(data, Mapping):
        raise CampaignError(f"{src}: expected a TOML document")
    check_keys(src, data, _SPEC_TOP, what="table", error=CampaignError)
    camp = data.get("campaign")
    if not isinstance(camp, Mapping):
        raise CampaignError(f"{src}: missing table [campaign]")
    check_keys(
        f"{src}: [campaign]", camp, _CAMPAIGN_KEYS, ("formation", "kind"), error=CampaignError
    )
    kind_name = as_choice(
        f"{src}: campaign.kind", camp["kind"], sorted(_KINDS), error=CampaignError
    )
    kind = _KINDS[kind_name]
    if not isinstance(camp["formation"], str):
        raise CampaignError(
            f"{src}: campaign.formation: expected a path, got {camp['formation']!r}"
        )
    fpath = Path(base_dir) / camp["formation"]
    try:
        fm = load_formation(fpath)
        ftext = fpath.read_text(encoding="utf-8")
    except FormationError as exc:
        raise CampaignError(f"{src}: campaign.formation: {exc}") from exc
    name = camp.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise CampaignError(f"{src}: campaign.name: expected a non-empty string, got {name!r}")
    seed = as_int(f"{src}: campaign.seed", camp.get("seed", 0), error=CampaignError)

    robot: int | None = None
    rb = None
    if kind.needs_robot or "robot" in camp:
        if "robot" not in camp:
            raise CampaignError(f"{src}: [campaign]: missing key 'robot' (kind {kind_name!r})")
        robot = as_int(f"{src}: campaign.robot", camp["robot"], error=CampaignError)
        ids = [r.id for r in fm.robots]
        if robot not in ids:
            raise CampaignError(
                f"{src}: campaign.robot: unknown robot id {robot}; the formation {fpath} has {ids}"
            )
        rb = fm.robot(robot)

    # options
    opts_raw = data.get("options", {})
    defaults = dict(kind.options)
    check_keys(
        f"{src}: [options]",
        opts_raw,
        defaults,
        note=f" for kind {kind_name!r}",
        error=CampaignError,
    )
    opts = dict(defaults)
    for k, v in opts_raw.items():
        if type(v) is not type(defaults[k]):
            raise CampaignError(
                f"{src}: options.{k}: expected a {type(defaults[k]).__name__}, got {v!r}"
            )
        opts[k] = v
    options = tuple(sorted(opts.items()))

    # axes: first every form and count (nothing made), then the cell limit, then the values
    axes_raw = data.get("axes", {})
    if not isinstance(axes_raw, Mapping):
        raise CampaignError(f"{src}: [axes] must be a table")
    for a in axes_raw:
        if a != "e0" and a not in _AXES:
            raise CampaignError(f"{src}: axes: unknown axis {a!r}; known: {sorted(['e0', *_AXES])}")
        if a not in kind.axes:
            raise CampaignError(
                f"{src}: axes.{a}: kind {kind_name!r} takes no axis {a!r}; it "
                f"takes {list(kind.axes)}"
            )
    made: dict[str, tuple] = {}
    counts: list[tuple[str, int]] = []
    for a in (n for n in _AXES if n in kind.axes):
        try:
            if a not in axes_raw:
                made[a] = (_AXES[a].default(fm, rb),)
            elif _AXES[a].count is None:
                made[a] = axis_values(a, axes_raw[a])
            else:
                count = _AXES[a].count
                assert count is not None
                counts.append((a, count(f"axes.{a}", axes_raw[a])))
                continue
        except CampaignError as exc:
            raise CampaignError(f"{src}: {exc}") from None
        if len(made[a]) > 1:
            counts.append((a, len(made[a])))

    e0: _E0Form | None = None
    if "e0" in kind.axes:
        if "e0" in axes_raw:
            e0 = _e0_form(f"{src}: axes.e0", axes_raw["e0"], seed)
        elif rb is not None:
            pt = (float(rb.e0[0]), float(rb.e0[1]))
            default: tuple[tuple[float, float], ...] = (pt,)
            e0 = _E0Form("default", 1, lambda: (default, None), {"points": 1})
        else:
            raise CampaignError(f"{src}: axes.e0 is required for kind {kind_name!r}")
        counts.append(("e0", e0.count))
    total = math.prod(n for _, n in counts)
    if cell_limit is not None and total > cell_limit:
        parts = " × ".join(
            f"{e0.describe['x'][2]} × {e0.describe['y'][2]} e0 grid"
            if name == "e0" and e0 is not None and e0.mode == "grid"
            else f"{n} {name}"
            for name, n in counts
            if n > 1
        )
        raise CampaignError(
            f"{src}: {total:,} cells ({parts}) exceed the cell limit of "
            f"{cell_limit:,}; refused before making any (raise the limit with "
            f"--cell-limit, or cell_limit= in Python)"
        )

    axes: list[tuple[str, tuple]] = []
    for a in (n for n in _AXES if n in kind.axes):
        if a not in made:
            try:
                made[a] = axis_values(a, axes_raw[a])
            except CampaignError as exc:
                raise CampaignError(f"{src}: {exc}") from None
        axes.append((a, made[a]))

    mode, grid = "default", None
    points: Sequence[tuple[float, float]] = ()
    e0_desc: dict[str, Any] = {"mode": "none", "n": 0}
    if e0 is not None:
        E = fm.system.E
        mode = e0.mode
        points, grid = e0.make()
        e0_desc = {"mode": mode, "n": e0.count, **e0.describe}
        if grid is not None:
            # E is convex and the grid's corners are grid points: the corners decide
            xs, ys = grid
            probe = [(x, y) for x in (xs[0], xs[-1]) for y in (ys[0], ys[-1])]
            for w, v in (("x", xs), ("y", ys)):
                if any(a >= b for a, b in itertools.pairwise(v)):
                    raise CampaignError(
                        f"{src}: axes.e0.grid.{w}: {len(v)} points in "
                        f"[{v[0]!r}, {v[-1]!r}] are not distinct in floating "
                        f"point (each cell once)"
                    )
        else:
            probe = list(points)
            if len(set(points)) != len(points):
                raise CampaignError(f"{src}: axes.e0: duplicate initial errors (each cell once)")
        inside = E.contains(np.array(probe))
        if not np.all(inside):
            j = int(np.argmin(inside))
            raise CampaignError(
                f"{src}: axes.e0: cell e0 = {list(probe[j])} lies outside the "
                f"error set E (half-widths {fm.e_max.tolist()})"
            )

    hm = camp.get("heatmap")
    if hm is not None:
        as_choice(f"{src}: campaign.heatmap", hm, kind.heatmap_fields, error=CampaignError)
    if hm is None and kind.heatmap_fields:
        hm = kind.heatmap_fields[0]

    normalised = {
        "format": STORE_FORMAT,
        "kind": kind_name,
        "robot": robot,
        "options": dict(options),
        "formation_sha256": _sha256(_canonical(tomllib.loads(ftext))),
        "axes": {a: list(v) for a, v in axes},
    }
    spec_hash, e0_sha = _spec_hash(normalised, points)
    normalised["e0"] = {**e0_desc, "sha256": e0_sha}
    return CampaignSpec(
        name,
        src,
        fpath,
        ftext,
        fm,
        kind_name,
        robot,
        seed,
        options,
        tuple(axes),
        mode,
        points,
        grid,
        hm,
        spec_hash,
        normalised,
    )


@dataclass(frozen=True)
class _E0Form:
    """A checked e0 axis before its points exist: the mode, the count, how to make them."""

    mode: str
    count: int
    make: Callable[[], tuple[Sequence[tuple[float, float]], Any]]
    describe: Mapping[str, Any]


def _e0_form(where: str, raw: Any, seed: int) -> _E0Form:
    def point(w: str, v: Any) -> tuple[float, float]:
        if not isinstance(v, list) or len(v) != 2:
            raise CampaignError(f"{w}: expected a point [x, y], got {v!r}")
        return (_num(w, v[0]), _num(w, v[1]))

    if isinstance(raw, list):
        pts = (point(where, raw),)
        return _E0Form("points", 1, lambda: (pts, None), {})
    forms = ("grid", "sample", "points")
    if not isinstance(raw, Mapping) or len(raw) != 1 or next(iter(raw)) not in forms:
        raise CampaignError(
            f"{where}: expected [x, y], {{grid = {{x = [lo, hi, n], y = [lo, hi, "
            f"n]}}}}, {{sample = {{x = [lo, hi], y = [lo, hi], n = ..}}}} or "
            f"{{points = [[x, y], ..]}}, got {raw!r}"
        )
    how, body = next(iter(raw.items()))
    w = f"{where}.{how}"
    if how == "points":
        if not isinstance(body, list) or not body:
            raise CampaignError(f"{w}: expected a non-empty list of points [x, y]")
        many = tuple(point(f"{w}[{i}]", v) for i, v in enumerate(body))
        return _E0Form("points", len(many), lambda: (many, None), {})
    if not isinstance(body, Mapping):
        raise CampaignError(f"{w}: expected a table, got {body!r}")
    keys = {"x", "y"} if how == "grid" else {"x", "y", "n"}
    if set(body) != keys:
        raise CampaignError(f"{w}: expected exactly the keys {sorted(keys)}, got {sorted(body)}")
    if how == "grid":
        xl, xh, nx = _span(f"{w}.x", body["x"], count=True)
        yl, yh, ny = _span(f"{w}.y", body["y"], count=True)

        def grid() -> tuple[Sequence[tuple[float, float]], Any]:
            xs = tuple(float(v) for v in np.linspace(xl, xh, nx))
            ys = tuple(float(v) for v in np.linspace(yl, yh, ny))
            return _GridPoints(xs, ys), (xs, ys)

        return _E0Form("grid", nx * ny, grid, {"x": [xl, xh, nx], "y": [yl, yh, ny]})
    xl, xh, _ = _span(f"{w}.x", body["x"], count=False)
    yl, yh, _ = _span(f"{w}.y", body["y"], count=False)
    n = as_int(f"{w}.n", body["n"], error=CampaignError)
    if n < 1:
        raise CampaignError(f"{w}.n: empty sample: n = {n}")

    def sample() -> tuple[Sequence[tuple[float, float]], Any]:
        pts = np.random.default_rng(seed).uniform([xl, yl], [xh, yh], size=(n, 2))
        return tuple((float(a), float(b)) for a, b in pts), None

    return _E0Form("sample", n, sample, {"x": [xl, xh], "y": [yl, yh], "seed": seed})


def _canonical(obj: Any) -> str:
    return json.dumps(
        obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False, default=str
    )


def _sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _spec_hash(
    normalised: Mapping[str, Any], points: Sequence[tuple[float, float]], *, chunk: int = 4096
) -> tuple[str, str]:
    """The spec hash, and the hash of the e0 list, streamed over the points.

    The spec hash is ``_sha256(_canonical({**normalised, "e0": [list(p) for p in points]}))``,
    exactly as stores of format 1 were named, so existing stores stay valid; but it is fed
    to SHA-256 a chunk of points at a time, so the point list never exists as one string.
    """
    whole, e0 = hashlib.sha256(), hashlib.sha256()
    body = {**normalised, "e0": None}
    whole.update(b"{")
    for i, k in enumerate(sorted(body)):
        whole.update((b"," if i else b"") + json.dumps(k).encode("ascii") + b":")
        if k != "e0":
            whole.update(_canonical(body[k]).encode("utf-8"))
            continue
        for h in (whole, e0):
            h.update(b"[")
        it, sep = iter(points), b""
        while part := [list(p) for p in itertools.islice(it, chunk)]:
            piece = sep + _canonical(part)[1:-1].encode("ascii")
            sep = b","
            for h in (whole, e0):
                h.update(piece)
        for h in (whole, e0):
            h.update(b"]")
    whole.update(b"}")
    return whole.hexdigest(), e0.hexdigest()
