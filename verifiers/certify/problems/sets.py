"""Sets of states for barrier certificates: boxes, balls, half-spaces, polynomial
inequalities, and their unions, intersections and differences.

Every set answers membership for a batch of points, samples points of itself (within an
optional bounding ``domain``, needed for unbounded sets), and covers itself with boxes: an
**outer** cover, a list of boxes whose union contains every point of the set (within the domain),
found by bisection with a sound classification of each box as inside the set, outside it, or
straddling its boundary (``classify``). The verifiers split the boxes further where a condition
cannot be proven.

Every set also describes itself by polynomials for sum-of-squares certificates
(``description``): a list of conjunctions, the set being the union over the conjunctions of the
points where every polynomial of it is ``>= 0`` (the closure, for a difference).

Points are rows: arrays of shape ``(N, dim)`` (a single point ``(dim,)`` is taken as one row).
Boundaries belong to the sets (all sets are closed), except the subtracted set of a difference.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Literal

import numpy as np

from verifiers.certify.algebra.polynomial import Polynomial

Place = Literal["in", "out", "partial"]
# places as codes, ordered so that an intersection's is its parts' least and a union's their
# greatest (classify_boxes)
OUT, PARTIAL, IN = 0, 1, 2
_CODES = {"out": OUT, "partial": PARTIAL, "in": IN}
# a relative margin far above the float error of the classifications' sums, so that rounding
# never puts a box wholly in or out of a set when it is not
_ROUNDING = 1e-12
_VOLUME_DRAWS = 1024  # draws per part to estimate a union's parts' volumes
MAX_CONJUNCTIONS = 1000  # in a set's polynomial description (``description``)


def _points(x: np.ndarray, dim: int) -> np.ndarray:
    """``x`` as rows of ``dim`` coordinates; ``ValueError`` for another width."""
    x = np.asarray(x, dtype=float)
    x = x.reshape(1, -1) if x.ndim == 1 else x
    if x.ndim != 2 or x.shape[1] != dim:
        raise ValueError(f"points must have shape (N, {dim}) or ({dim},), got {x.shape}")
    return x


class StateSet(ABC):
    """A closed set of states in ``R^dim`` (see the module docstring)."""

    dim: int

    @abstractmethod
    def contains(self, x: np.ndarray) -> np.ndarray:
        """``(N,)`` bools: which points lie in the set."""

    @abstractmethod
    def classify(self, box: Box) -> Place:
        """Soundly, where ``box`` lies: ``in`` only if every point of it is in the set,
        ``out`` only if none is, else ``partial``."""

    def classify_boxes(self, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        """:meth:`classify` for each box ``[low_k, high_k]`` (``(N, dim)``) at once, as the
        codes :data:`OUT`, :data:`PARTIAL`, :data:`IN`: ``(N,)`` ints."""
        return np.array([_CODES[self.classify(Box(lo, hi))]
                         for lo, hi in zip(low, high, strict=True)], dtype=int)  # fmt: skip

    @abstractmethod
    def bounding_box(self) -> Box | None:
        """A box containing the set, or None when it is unbounded."""

    @abstractmethod
    def description(self) -> list[list[Polynomial]]:
        """The set as a union of conjunctions of ``g(x) >= 0`` (see the module docstring)."""

    def bounded_region(self, domain: Box | None) -> Box:
        """The box to sample and cover in: the set's bounding box within ``domain``;
        ``ValueError`` for an unbounded set without a domain."""
        bounds = self.bounding_box()
        if domain is not None:
            if domain.dim != self.dim:
                raise ValueError(f"the domain has dimension {domain.dim}, the set {self.dim}")
            if bounds is not None and (
                (bounds.low > domain.high).any() or (bounds.high < domain.low).any()
            ):
                raise ValueError(f"the {type(self).__name__} lies outside the domain")
            bounds = domain if bounds is None else bounds.intersect(domain)
        if bounds is None:
            raise ValueError(f"{type(self).__name__} is unbounded: give a bounding domain Box")
        return bounds

    def sample(
        self, n: int, rng: np.random.Generator, domain: Box | None = None, max_tries: int = 100
    ) -> np.ndarray:
        """``(n, dim)`` points drawn uniformly from the set (within ``domain``), by rejection
        from its bounding box (``max_tries`` batches of ``max(n, 64)`` draws); ``ValueError``
        when too few land in it: a set that fills too little of its box (see the message)."""
        region = self.bounded_region(domain)
        found: list[np.ndarray] = []
        count = 0
        for _ in range(max_tries):
            draws = region.sample(max(n, 64), rng)
            keep = draws[self.contains(draws)]
            found.append(keep)
            count += len(keep)
            if count >= n:
                return np.concatenate(found)[:n]
        raise ValueError(
            f"only {count} of {max_tries * max(n, 64)} draws from its bounding box"
            f"{' within the domain' if domain is not None else ''} fell in the "
            f"{type(self).__name__}, too few to sample {n} points by rejection: it is empty or "
            "fills too little of that box; give it a tighter bounding box (intersect it with a "
            "box around it) or write it as a union of parts (each part is sampled on its own)"
        )

    def cover(self, domain: Box | None = None, depth: int = 8) -> list[Box]:
        """Boxes whose union contains every point of the set within ``domain``: the bounding
        region bisected (longest side first) ``depth`` times where a box straddles the
        boundary; boxes classified ``out`` are dropped, the rest kept."""
        if depth < 0:
            raise ValueError(f"depth must be >= 0, got {depth}")
        pending = [(self.bounded_region(domain), 0)]
        kept: list[Box] = []
        while pending:
            box, level = pending.pop()
            place = self.classify(box)
            if place == "out":
                continue
            if place == "in" or level >= depth:
                kept.append(box)
            else:
                pending.extend((half, level + 1) for half in box.bisect())
        return kept

    def __or__(self, other: StateSet) -> Union:
        return Union((self, other))

    def __and__(self, other: StateSet) -> Intersection:
        return Intersection((self, other))

    def __sub__(self, other: StateSet) -> Difference:
        return Difference(self, other)


@dataclass(frozen=True, eq=False)
class Box(StateSet):
    """``{x : low <= x <= high}`` (per coordinate; ``low <= high``, finite)."""

    low: np.ndarray
    high: np.ndarray

    def __post_init__(self) -> None:
        low = np.asarray(self.low, dtype=float).reshape(-1)
        high = np.asarray(self.high, dtype=float).reshape(-1)
        if low.shape != high.shape or not (np.isfinite(low).all() and np.isfinite(high).all()):
            raise ValueError("a Box needs finite low and high bounds of one shape")
        if (low > high).any():
            raise ValueError(f"a Box needs low <= high, got {low} and {high}")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)

    @property
    def dim(self) -> int:  # type: ignore[override]
        """The dimension."""
        return self.low.size

    def contains(self, x: np.ndarray) -> np.ndarray:
        x = _points(x, self.dim)
        return ((x >= self.low) & (x <= self.high)).all(axis=1)

    def classify(self, box: Box) -> Place:
        if (box.low >= self.low).all() and (box.high <= self.high).all():
            return "in"
        if (box.high < self.low).any() or (box.low > self.high).any():
            return "out"
        return "partial"

    def classify_boxes(self, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        inside = (low >= self.low).all(axis=1) & (high <= self.high).all(axis=1)
        outside = (high < self.low).any(axis=1) | (low > self.high).any(axis=1)
        return np.where(inside, IN, np.where(outside, OUT, PARTIAL))

    def bounding_box(self) -> Box:
        return self

    def description(self) -> list[list[Polynomial]]:
        """``(x_i - low_i)(high_i - x_i) >= 0`` for every coordinate."""
        return [[
            (Polynomial.variable(i, self.dim) - lo) * (hi - Polynomial.variable(i, self.dim))
            for i, (lo, hi) in enumerate(zip(self.low.tolist(), self.high.tolist(), strict=True))
        ]]  # fmt: skip

    def sample(
        self, n: int, rng: np.random.Generator, domain: Box | None = None, max_tries: int = 100
    ) -> np.ndarray:
        """``(n, dim)`` uniform points (within ``domain``)."""
        region = self.bounded_region(domain) if domain is not None else self
        return rng.uniform(region.low, region.high, size=(n, self.dim))

    def intersect(self, other: Box) -> Box:
        """The common box; ``ValueError`` when they do not meet."""
        low, high = np.maximum(self.low, other.low), np.minimum(self.high, other.high)
        if (low > high).any():
            raise ValueError("the boxes do not intersect")
        return Box(low, high)

    def bisect(self) -> tuple[Box, Box]:
        """The two halves across the longest side."""
        axis = int(np.argmax(self.high - self.low))
        middle = 0.5 * (self.low[axis] + self.high[axis])
        upper, lower = self.high.copy(), self.low.copy()
        upper[axis], lower[axis] = middle, middle
        return Box(self.low, upper), Box(lower, self.high)


@dataclass(frozen=True, eq=False)
class Ball(StateSet):
    """``{x : |x - centre| <= radius}`` (Euclidean; ``radius > 0``)."""

    centre: np.ndarray
    radius: float

    def __post_init__(self) -> None:
        centre = np.asarray(self.centre, dtype=float).reshape(-1)
        if not (np.isfinite(centre).all() and np.isfinite(self.radius) and self.radius > 0):
            raise ValueError("a Ball needs a finite centre and a finite radius > 0")
        object.__setattr__(self, "centre", centre)
        object.__setattr__(self, "radius", float(self.radius))

    @property
    def dim(self) -> int:  # type: ignore[override]
        """The dimension."""
        return self.centre.size

    def contains(self, x: np.ndarray) -> np.ndarray:
        x = _points(x, self.dim)
        return ((x - self.centre) ** 2).sum(axis=1) <= self.radius**2

    def classify(self, box: Box) -> Place:
        code = int(self.classify_boxes(box.low[None], box.high[None])[0])
        return ("out", "partial", "in")[code]

    def classify_boxes(self, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        nearest = np.clip(self.centre, low, high)
        farthest = np.where(np.abs(low - self.centre) > np.abs(high - self.centre), low, high)
        r2 = self.radius**2
        far2 = ((farthest - self.centre) ** 2).sum(axis=1)
        near2 = ((nearest - self.centre) ** 2).sum(axis=1)
        reach = ((np.abs(self.centre) + np.abs(farthest)) ** 2).sum(axis=1)
        slack = _ROUNDING * (r2 + far2 + reach)
        return np.where(far2 + slack <= r2, IN, np.where(near2 - slack > r2, OUT, PARTIAL))

    def bounding_box(self) -> Box:
        return Box(self.centre - self.radius, self.centre + self.radius)

    def description(self) -> list[list[Polynomial]]:
        """``radius^2 - |x - centre|^2 >= 0``."""
        square = sum(
            ((Polynomial.variable(i, self.dim) - c) ** 2 for i, c in enumerate(self.centre)),
            Polynomial.constant(0.0, self.dim),
        )
        return [[self.radius**2 - square]]

    def sample(
        self, n: int, rng: np.random.Generator, domain: Box | None = None, max_tries: int = 100
    ) -> np.ndarray:
        """``(n, dim)`` uniform points: a uniform direction, a radius ``R U^(1/dim)``; with a
        ``domain``, by rejection as for any set."""
        if domain is not None:
            return super().sample(n, rng, domain, max_tries)
        direction = rng.normal(size=(n, self.dim))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        radius = self.radius * rng.uniform(size=(n, 1)) ** (1.0 / self.dim)
        return self.centre + radius * direction


@dataclass(frozen=True, eq=False)
class HalfSpace(StateSet):
    """``{x : normal . x <= offset}`` (unbounded: sampling and covers need a domain)."""

    normal: np.ndarray
    offset: float

    def __post_init__(self) -> None:
        normal = np.asarray(self.normal, dtype=float).reshape(-1)
        if not (np.isfinite(normal).all() and np.any(normal != 0) and np.isfinite(self.offset)):
            raise ValueError("a HalfSpace needs a finite, non-zero normal and a finite offset")
        object.__setattr__(self, "normal", normal)
        object.__setattr__(self, "offset", float(self.offset))

    @property
    def dim(self) -> int:  # type: ignore[override]
        """The dimension."""
        return self.normal.size

    def contains(self, x: np.ndarray) -> np.ndarray:
        return _points(x, self.dim) @ self.normal <= self.offset

    def classify(self, box: Box) -> Place:
        low = np.where(self.normal > 0, box.low, box.high) @ self.normal
        high = np.where(self.normal > 0, box.high, box.low) @ self.normal
        slack = _ROUNDING * (np.abs(self.normal) @ np.maximum(np.abs(box.low), np.abs(box.high))
                             + abs(self.offset))  # fmt: skip
        if high + slack <= self.offset:
            return "in"
        if low - slack > self.offset:
            return "out"
        return "partial"

    def bounding_box(self) -> None:
        return None

    def description(self) -> list[list[Polynomial]]:
        """``offset - normal . x >= 0``."""
        linear = sum(
            (a * Polynomial.variable(i, self.dim) for i, a in enumerate(self.normal.tolist())),
            Polynomial.constant(0.0, self.dim),
        )
        return [[self.offset - linear]]


@dataclass(frozen=True, eq=False)
class PolynomialSet(StateSet):
    """``{x : polynomial(x) >= 0}`` (unbounded in general: sampling and covers need a
    domain); boxes are classified by the polynomial's interval bounds on them."""

    polynomial: Polynomial

    @property
    def dim(self) -> int:  # type: ignore[override]
        """The dimension."""
        return self.polynomial.n_vars

    def contains(self, x: np.ndarray) -> np.ndarray:
        return self.polynomial(_points(x, self.dim)) >= 0

    def classify(self, box: Box) -> Place:
        lower, upper = self.polynomial.interval(box.low, box.high)
        if lower >= 0:
            return "in"
        return "out" if upper < 0 else "partial"

    def classify_boxes(self, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        lower, upper = self.polynomial.interval(np.atleast_2d(low), np.atleast_2d(high))
        return np.where(lower >= 0, IN, np.where(upper < 0, OUT, PARTIAL))

    def bounding_box(self) -> None:
        return None

    def description(self) -> list[list[Polynomial]]:
        """The polynomial itself."""
        return [[self.polynomial]]


class _Combination(StateSet):
    """A set made of others of one dimension."""

    def __init__(self, parts: tuple[StateSet, ...]) -> None:
        if len(parts) < 2 or len({p.dim for p in parts}) != 1:
            raise ValueError("combine at least two sets of one dimension")
        self.parts = parts
        self.dim = parts[0].dim


class Union(_Combination):
    """The points in any of ``parts``; sampled part by part (:meth:`sample`), so that a union
    of small parts far apart samples as well as its parts do. A union among the parts is
    flattened into them (``a | b | c`` has three parts)."""

    def __init__(self, parts: tuple[StateSet, ...]) -> None:
        super().__init__(
            tuple(q for p in parts for q in (p.parts if isinstance(p, Union) else (p,)))
        )

    def sample(
        self, n: int, rng: np.random.Generator, domain: Box | None = None, max_tries: int = 100
    ) -> np.ndarray:
        """``(n, dim)`` points of the union (within ``domain``): each draw picks a part with
        probability proportional to its volume (estimated from ``_VOLUME_DRAWS`` draws in its
        bounding box, exact for boxes), then a uniform point of that part, kept with
        probability ``1 / k`` where ``k`` parts hold it, so that overlaps are not drawn more
        often: uniform on the union up to the volume estimates. When a part cannot be sampled,
        by rejection from the union's bounding box (:meth:`StateSet.sample`)."""
        weights = np.array([_volume(part, rng, domain) for part in self.parts])
        if not (np.isfinite(weights).all() and weights.sum() > 0):  # unbounded, or empty
            return super().sample(n, rng, domain, max_tries)
        chances = weights / weights.sum()
        drawn = [part for part, w in zip(self.parts, weights, strict=True) if w > 0]
        found: list[np.ndarray] = []
        count = 0
        try:
            for _ in range(max_tries):
                picks = np.bincount(rng.choice(len(self.parts), size=max(n, 64), p=chances),
                                    minlength=len(self.parts))  # fmt: skip
                draws = np.concatenate([part.sample(int(k), rng, domain, max_tries)
                                        for part, k in zip(self.parts, picks, strict=True)
                                        if k])  # fmt: skip
                holders = np.sum([part.contains(draws) for part in drawn], axis=0)
                keep = draws[(holders > 0) & (rng.uniform(size=len(draws)) * holders < 1)]
                found.append(keep[rng.permutation(len(keep))])  # parts mixed before the cut
                count += len(keep)
                if count >= n:
                    return np.concatenate(found)[:n]
        except ValueError:  # a part too thin to sample by itself: the union as a whole
            pass
        return super().sample(n, rng, domain, max_tries)

    def contains(self, x: np.ndarray) -> np.ndarray:
        return np.any([p.contains(x) for p in self.parts], axis=0)

    def classify(self, box: Box) -> Place:
        places = [p.classify(box) for p in self.parts]
        if "in" in places:
            return "in"
        return "out" if all(p == "out" for p in places) else "partial"

    def classify_boxes(self, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        return np.max([p.classify_boxes(low, high) for p in self.parts], axis=0)

    def bounding_box(self) -> Box | None:
        boxes = [p.bounding_box() for p in self.parts]
        if any(b is None for b in boxes):
            return None
        return Box(np.min([b.low for b in boxes], axis=0), np.max([b.high for b in boxes], axis=0))

    def description(self) -> list[list[Polynomial]]:
        """Every part's conjunctions."""
        return [conjunction for part in self.parts for conjunction in part.description()]


class Intersection(_Combination):
    """The points in every one of ``parts``."""

    def contains(self, x: np.ndarray) -> np.ndarray:
        return np.all([p.contains(x) for p in self.parts], axis=0)

    def classify(self, box: Box) -> Place:
        places = [p.classify(box) for p in self.parts]
        if "out" in places:
            return "out"
        return "in" if all(p == "in" for p in places) else "partial"

    def classify_boxes(self, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        return np.min([p.classify_boxes(low, high) for p in self.parts], axis=0)

    def bounding_box(self) -> Box | None:
        boxes = [b for b in (p.bounding_box() for p in self.parts) if b is not None]
        if not boxes:
            return None
        low, high = np.max([b.low for b in boxes], axis=0), np.min([b.high for b in boxes], axis=0)
        return Box(low, np.maximum(low, high))  # empty: a degenerate box, classified out

    def description(self) -> list[list[Polynomial]]:
        """Every choice of one conjunction per part, joined."""
        return _conjoin([part.description() for part in self.parts])


class Difference(StateSet):
    """The points of ``kept`` not in ``removed`` (nor on its boundary: the one set here that
    is not closed)."""

    def __init__(self, kept: StateSet, removed: StateSet) -> None:
        if kept.dim != removed.dim:
            raise ValueError("subtract a set of the same dimension")
        self.kept, self.removed = kept, removed
        self.dim = kept.dim

    def contains(self, x: np.ndarray) -> np.ndarray:
        return self.kept.contains(x) & ~self.removed.contains(x)

    def classify(self, box: Box) -> Place:
        kept, removed = self.kept.classify(box), self.removed.classify(box)
        if kept == "out" or removed == "in":
            return "out"
        return "in" if kept == "in" and removed == "out" else "partial"

    def classify_boxes(self, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        # out where kept is out or removed in; in where kept is in and removed out
        return np.minimum(self.kept.classify_boxes(low, high),
                          IN - self.removed.classify_boxes(low, high))  # fmt: skip

    def bounding_box(self) -> Box | None:
        return self.kept.bounding_box()

    def description(self) -> list[list[Polynomial]]:
        """The closure: ``kept``, and for every conjunction of ``removed`` one of its
        polynomials ``<= 0`` (``-g >= 0``)."""
        outside = [[[-g] for g in conjunction] for conjunction in self.removed.description()]
        return _conjoin([self.kept.description(), *outside])


def _volume(region: StateSet, rng: np.random.Generator, domain: Box | None) -> float:
    """The volume of the set (within ``domain``): its bounding region's, times the fraction of
    ``_VOLUME_DRAWS`` uniform draws there that fall in it (none for a box); 0 outside the
    domain."""
    try:
        bounds = region.bounded_region(domain)
    except ValueError:  # outside the domain; an unbounded set without one fails in sample()
        return 0.0 if domain is not None else math.inf
    volume = float(np.prod(bounds.high - bounds.low))
    if isinstance(region, Box) or volume == 0:
        return volume
    return volume * float(region.contains(bounds.sample(_VOLUME_DRAWS, rng)).mean())


def _conjoin(alternatives: list[list[list[Polynomial]]]) -> list[list[Polynomial]]:
    """Distribute a conjunction of unions: every choice of one conjunction from each union."""
    size = math.prod(len(union) for union in alternatives)
    if size > MAX_CONJUNCTIONS:
        raise ValueError(f"the set's polynomial description would have {size} conjunctions, "
                         f"more than the limit of {MAX_CONJUNCTIONS}: intersections and "
                         "differences of unions multiply out; SOS cannot treat it")  # fmt: skip
    result: list[list[Polynomial]] = [[]]
    for union in alternatives:
        result = [chosen + conjunction for chosen in result for conjunction in union]
    return result
