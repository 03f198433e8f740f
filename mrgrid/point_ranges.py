"""Grid point ranges as users type them: ``0-3,7,10-12`` ↔ a sorted list of point indices."""

from __future__ import annotations

from collections.abc import Iterator


def _ranges(spec: str) -> Iterator[tuple[str, int, int]]:
    """(token, first, last) of each inclusive range of ``spec``; ``ValueError`` naming a bad or reversed one."""
    for token in spec.replace(" ", "").split(","):
        lo, sep, hi = token.partition("-")
        try:
            a = int(lo)
            b = int(hi) if sep else a
        except ValueError:
            raise ValueError(f"bad point range {token!r} in {spec!r}; expected e.g. '0-20,25'") from None
        if b < a:
            raise ValueError(f"reversed point range {token!r} in {spec!r}")
        yield token, a, b


def expand_ranges(spec: str) -> list[int]:
    """The sorted indices of a range list such as ``"1, 4-6"`` (no grid to bound them; ``""`` = none)."""
    if not spec.strip():
        return []
    return sorted({n for _, a, b in _ranges(spec) for n in range(a, b + 1)})


def parse_points(spec: str | None, n_points: int) -> list[int]:
    """Grid point indices from a range list such as ``"0-20,25"`` (inclusive ranges), sorted.

    ``None`` or ``""`` or ``"all"`` selects every point. Raises ``ValueError`` naming the
    bad token for syntax errors, reversed ranges and indices outside ``0..n_points-1``.
    """
    if n_points < 1:
        raise ValueError(f"the grid has {n_points} points; nothing to bake")
    if spec is None or spec.strip() in ("", "all"):
        return list(range(n_points))
    chosen: set[int] = set()
    for token, a, b in _ranges(spec):
        if a < 0 or b >= n_points:
            raise ValueError(f"point range {token!r} outside the grid's points 0-{n_points - 1}")
        chosen.update(range(a, b + 1))
    return sorted(chosen)


def format_points(points: list[int]) -> str:
    """The shortest range list of ``points`` (inverse of ``parse_points``): [0,1,2,5] → ``"0-2,5"``."""
    out: list[str] = []
    pts = sorted(set(points))
    i = 0
    while i < len(pts):
        j = i
        while j + 1 < len(pts) and pts[j + 1] == pts[j] + 1:
            j += 1
        out.append(str(pts[i]) if i == j else f"{pts[i]}-{pts[j]}")
        i = j + 1
    return ",".join(out)
