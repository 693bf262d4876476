"""Program trees stored flat, genomes, and their text, wire and hash forms.

A :class:`Tree` is a prefix-order sequence of nodes; node ``i`` has an instruction
symbol ``ops[i]``, ``arities[i]`` children, numeric parameters ``params[i]`` and the
grammar variable ``variables[i]`` it was derived from (``None`` in hand-written,
unconstrained subprograms). The subtree rooted at ``i`` is the slice
``[i, end(i))``, so slicing, copying and hashing are cheap.

Text form (S-expressions): ``OP(name=value,...)[child child ...]``; parameters and
brackets are omitted when empty. Floats are written with ``repr`` so the text parses
back to exactly the same tree. Wire form: a msgpack-ready dict of lists.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from typing import Any

import msgpack

from .instructions import spec


class TreeError(ValueError):
    """A malformed tree, text or wire form."""


class _cached:
    """``functools.cached_property`` without the lock Python 3.11 takes on each first
    access: the value is stored in the instance's ``__dict__``, which lookup finds first."""

    def __init__(self, func: Any) -> None:
        self.func, self.attrname, self.__doc__ = func, func.__name__, func.__doc__

    def __get__(self, instance: Any, owner: type | None = None) -> Any:
        if instance is None:
            return self
        return instance.__dict__.setdefault(self.attrname, self.func(instance))


@dataclass(frozen=True)
class Tree:
    """A program tree in flat prefix order (see module docstring)."""

    ops: tuple[str, ...]
    arities: tuple[int, ...]
    params: tuple[tuple[float, ...], ...]
    variables: tuple[str | None, ...]

    def __post_init__(self) -> None:
        n = len(self.ops)
        if not n or not (len(self.arities) == len(self.params) == len(self.variables) == n):
            raise TreeError("tree arrays must be non-empty and of equal length")
        open_slots = 1
        for i, (op, ar, ps) in enumerate(zip(self.ops, self.arities, self.params, strict=True)):
            if open_slots == 0:
                raise TreeError(f"node {i} ({op}) lies outside the tree (too many nodes)")
            s = spec(op)
            if ar not in s.arities:
                raise TreeError(f"node {i} ({op}) has {ar} children; allowed: {s.arities}")
            if len(ps) != len(s.params):
                raise TreeError(f"node {i} ({op}) has {len(ps)} parameters, expects "
                                f"{len(s.params)}")
            open_slots += ar - 1
        if open_slots != 0:
            raise TreeError(f"tree is incomplete: {open_slots} missing children")

    def __len__(self) -> int:
        return len(self.ops)

    @_cached
    def ends(self) -> tuple[int, ...]:
        """``ends[i]`` = one past the last node of the subtree rooted at ``i``."""
        n = len(self.ops)
        ends = [0] * n
        stack: list[list[int]] = []  # [node, remaining children]
        for i in range(n):
            stack.append([i, self.arities[i]])
            while stack and stack[-1][1] == 0:
                node, _ = stack.pop()
                ends[node] = i + 1
                if stack:
                    stack[-1][1] -= 1
        return tuple(ends)

    def children(self, i: int) -> list[int]:
        """Indices of the children of node ``i``, in order."""
        out, j = [], i + 1
        for _ in range(self.arities[i]):
            out.append(j)
            j = self.ends[j]
        return out

    def subtree(self, i: int) -> Tree:
        """The subtree rooted at node ``i`` as a tree of its own."""
        e = self.ends[i]
        return Tree(self.ops[i:e], self.arities[i:e], self.params[i:e], self.variables[i:e])

    def replace(self, i: int, sub: Tree) -> Tree:
        """A copy with the subtree rooted at ``i`` replaced by ``sub``."""
        e = self.ends[i]
        return Tree(
            self.ops[:i] + sub.ops + self.ops[e:],
            self.arities[:i] + sub.arities + self.arities[e:],
            self.params[:i] + sub.params + self.params[e:],
            self.variables[:i] + sub.variables + self.variables[e:],
        )

    def with_params(self, i: int, values: tuple[float, ...]) -> Tree:
        """A copy with node ``i``'s parameters replaced."""
        params = list(self.params)
        params[i] = tuple(float(v) for v in values)
        return Tree(self.ops, self.arities, tuple(params), self.variables)

    # -- text form ---------------------------------------------------------------
    def to_text(self) -> str:
        """The S-expression text form (see module docstring)."""
        parts: list[str] = []

        def emit(i: int) -> None:
            op = self.ops[i]
            parts.append(op)
            if self.params[i]:
                names = [p.name for p in spec(op).params]
                vals = ",".join(f"{n}={_fmt(op, n, v)}" for n, v in zip(names, self.params[i],
                                                                         strict=True))
                parts.append(f"({vals})")
            kids = self.children(i)
            if kids:
                parts.append("[")
                for k, c in enumerate(kids):
                    if k:
                        parts.append(" ")
                    emit(c)
                parts.append("]")

        emit(0)
        return "".join(parts)

    def __str__(self) -> str:
        return self.to_text()

    # -- wire form ---------------------------------------------------------------
    def to_wire(self) -> dict:
        """Compact msgpack-ready form; :meth:`from_wire` inverts it exactly."""
        return {"o": list(self.ops), "a": list(self.arities),
                "p": [list(p) for p in self.params], "v": list(self.variables)}

    @_cached
    def packed(self) -> bytes:
        """``msgpack.packb(self.to_wire())``, computed once (trees are immutable); msgpack
        packs tuples as arrays, so the tuples need no copying into lists."""
        return msgpack.packb({"o": self.ops, "a": self.arities, "p": self.params,
                              "v": self.variables}, use_bin_type=True)

    @classmethod
    def from_wire(cls, d: dict) -> Tree:
        """Rebuild a tree from :meth:`to_wire` output; TreeError if malformed."""
        try:
            return cls(tuple(str(o) for o in d["o"]), tuple(int(a) for a in d["a"]),
                       tuple(tuple(float(x) for x in p) for p in d["p"]),
                       tuple(None if v is None else str(v) for v in d["v"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise TreeError(f"malformed tree wire form: {exc}") from exc


def _fmt(op: str, name: str, v: float) -> str:
    return str(int(v)) if op == "JP" else repr(float(v))


_TOKEN = re.compile(r"\s*(?:(?P<op>[A-Z][A-Z0-9]*)|(?P<sym>[\[\]()=,])"
                    r"|(?P<num>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?inf|nan)"
                    r"|(?P<name>[a-z_]+))")


def parse_tree(text: str) -> Tree:
    """Parse the text form into a tree whose variables are all ``None``.

    Use :func:`sgoce_dist.core.grammar.parse` to parse *and* annotate variables.
    """
    tokens: list[tuple[str, str, int]] = []
    pos = 0
    text = text.strip()
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if not m or m.end() == pos:
            raise TreeError(f"unexpected character {text[pos]!r} at offset {pos} in {text!r}")
        kind = m.lastgroup or ""
        tokens.append((kind, m.group(kind), m.start(kind)))
        pos = m.end()
        while pos < len(text) and text[pos].isspace():
            pos += 1
    ops: list[str] = []
    arities: list[int] = []
    params: list[tuple[float, ...]] = []
    k = 0

    def expect(kind: str, value: str | None = None) -> str:
        nonlocal k
        if k >= len(tokens):
            raise TreeError(f"unexpected end of text, expected {value or kind} in {text!r}")
        tk, tv, tp = tokens[k]
        if tk != kind or (value is not None and tv != value):
            raise TreeError(f"expected {value or kind} at offset {tp}, found {tv!r} in {text!r}")
        k += 1
        return tv

    def peek(value: str) -> bool:
        return k < len(tokens) and tokens[k][1] == value

    def node() -> None:
        op = expect("op")
        s = spec(op)
        idx = len(ops)
        ops.append(op)
        arities.append(0)
        vals: dict[str, float] = {}
        if peek("("):
            expect("sym", "(")
            while not peek(")"):
                name = expect("name")
                if name in vals:
                    raise TreeError(f"{op}: parameter {name!r} given twice in {text!r}")
                expect("sym", "=")
                vals[name] = float(expect("num"))
                if not peek(")"):
                    expect("sym", ",")
            expect("sym", ")")
        names = [p.name for p in s.params]
        if sorted(vals) != sorted(names):
            raise TreeError(f"{op} takes parameters {names}, got {sorted(vals)} in {text!r}")
        params.append(tuple(vals[n] for n in names))
        if peek("["):
            expect("sym", "[")
            n = 0
            while not peek("]"):
                node()
                n += 1
            expect("sym", "]")
            arities[idx] = n

    node()
    if k != len(tokens):
        raise TreeError(f"trailing text at offset {tokens[k][2]} in {text!r}")
    return Tree(tuple(ops), tuple(arities), tuple(params), (None,) * len(ops))


_GENOME_MAP = msgpack.packb({"subprograms": []})[:-1]   # {"subprograms": + array header


@dataclass(frozen=True)
class Genome:
    """A developmental program: subprograms indexed 0..n-1 (``JP k`` jumps to ``k``)."""

    subprograms: tuple[Tree, ...]

    def __post_init__(self) -> None:
        if not self.subprograms:
            raise TreeError("a genome needs at least one subprogram")

    def replace(self, k: int, tree: Tree) -> Genome:
        """A copy with subprogram ``k`` replaced."""
        subs = list(self.subprograms)
        subs[k] = tree
        return Genome(tuple(subs))

    def to_text(self) -> str:
        """One line per subprogram: ``k: <tree text>``."""
        return "\n".join(f"{k}: {t.to_text()}" for k, t in enumerate(self.subprograms))

    def to_wire(self) -> dict:
        """Msgpack-ready form that :meth:`from_wire` inverts exactly."""
        return {"subprograms": [t.to_wire() for t in self.subprograms]}

    @classmethod
    def from_wire(cls, d: dict) -> Genome:
        """Rebuild a genome from :meth:`to_wire`; TreeError if malformed."""
        try:
            return cls(tuple(Tree.from_wire(t) for t in d["subprograms"]))
        except (KeyError, TypeError) as exc:
            raise TreeError(f"malformed genome wire form: {exc!r}") from exc

    @_cached
    def packed(self) -> bytes:
        """``msgpack.packb(self.to_wire())``, assembled from the subprograms' cached
        packed forms (an offspring shares its unchanged subprograms with its parents)."""
        n = len(self.subprograms)
        head = (bytes([0x90 | n]) if n < 16 else
                b"\xdc" + n.to_bytes(2, "big") if n < 65536 else b"\xdd" + n.to_bytes(4, "big"))
        return b"".join([_GENOME_MAP, head, *(t.packed for t in self.subprograms)])

    @_cached
    def _hash(self) -> str:
        return hashlib.sha256(self.packed).hexdigest()[:32]

    def content_hash(self) -> str:
        """Stable hex digest (sha256 of the canonical msgpack wire form, 128 bits)."""
        return self._hash
