"""Infix parser (hand-written Pratt) and post-order decoder, with errors that point at the fault.

``parse`` accepts ASCII (``G F X ! U & |``, also ``~ && ||``) and the pretty symbols
(``□ ◇ ○ ¬ ∧ ∨``), plus the constants ``true``/``false``.  By default every syntactically valid
formula over ``PROPOSITIONS`` is accepted; pass ``formalism=`` to reject ``!``/``X`` unless that
formalism enables them, and ``atoms=`` to restrict (or ``atoms=None`` to allow any identifier).

Both entry points accept at most :data:`MAX_FORMULA_SIZE` symbols (and ``parse`` at most that
many nested parentheses): every recursive function on formulas (printing, grounding,
evaluation, automata, this parser) then stays far inside Python's recursion limit, and a longer
input is one ``LTLSyntaxError`` instead of a ``RecursionError`` somewhere later.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable

from .formula import Formula
from .symbols import ARITY, CONSTANTS, PRECEDENCE, PROPOSITIONS, RIGHT_ASSOC, UNARY, Formalism

#: The most symbols (atoms, constants, operators) a parsed formula may have; the machine
#: dataset's longest formula has 17, the decoders' budget is 20.
MAX_FORMULA_SIZE = 128

_OPERATOR_WORDS = {"G": "G", "F": "F", "X": "X", "U": "U"}
_SYMBOLS = {
    "(": "(", ")": ")", "!": "!", "~": "!", "&": "&", "|": "|",
    "□": "G", "◇": "F", "○": "X", "¬": "!", "∧": "&", "∨": "|",
}


class LTLSyntaxError(ValueError):
    """A malformed formula.  ``position`` is the 0-based character (``parse``) or token
    (``from_rpn``) index of the fault; the message shows it with a caret."""

    def __init__(self, message: str, position: int, text: str | None = None, caret: int = -1):
        self.message = message
        self.position = position
        self.text = text
        full = message
        if text is not None:
            caret = position if caret < 0 else caret
            full = f'{message} in "{text}"\n    {text}\n    {" " * caret}^'
        super().__init__(full)


def _describe(kind: str, value: str) -> str:
    if kind == "end":
        return "end of input"
    if kind in ("atom", "const"):
        return f"atom {value!r}" if kind == "atom" else f"constant {value!r}"
    return f"{value!r}"


def _tokenize(text: str) -> list[tuple[str, str, int]]:
    """Split into (kind, value, column) with kind in atom/const/unary/binary/(/)/end."""
    out: list[tuple[str, str, int]] = []
    i, n = 0, len(text)
    while i < n:
        ch = text[i]
        if ch.isspace():
            i += 1
            continue
        if ch.isalpha() or ch == "_":
            j = i + 1
            while j < n and (text[j].isalnum() or text[j] == "_"):
                j += 1
            word = text[i:j]
            if word in _OPERATOR_WORDS:
                op = _OPERATOR_WORDS[word]
                out.append(("binary" if op == "U" else "unary", op, i))
            elif word in CONSTANTS:
                out.append(("const", word, i))
            else:
                out.append(("atom", word, i))
            i = j
            continue
        sym = _SYMBOLS.get(ch)
        if sym is None:
            raise LTLSyntaxError(f"unknown character {ch!r} at column {i + 1}", i, text)
        if sym in ("&", "|") and i + 1 < n and text[i + 1] == ch:
            out.append(("binary", sym, i))
            i += 2
            continue
        kind = sym if sym in "()" else ("unary" if sym in UNARY else "binary")
        out.append((kind, sym, i))
        i += 1
    out.append(("end", "", n))
    return out


def _check_size(toks: list[tuple[str, str, int]]) -> None:
    """Raise ``LTLSyntaxError`` past ``MAX_FORMULA_SIZE`` symbols or nested parentheses (the
    message leaves out the text: it is long)."""
    symbols = depth = 0
    for kind, _, pos in toks:
        if kind == "(":
            depth += 1
            if depth > MAX_FORMULA_SIZE:
                raise LTLSyntaxError(f"parentheses nested more than {MAX_FORMULA_SIZE} deep at "
                                     f"column {pos + 1}", pos)
        elif kind == ")":
            depth -= 1
        elif kind != "end":
            symbols += 1
            if symbols > MAX_FORMULA_SIZE:
                raise LTLSyntaxError(f"formula longer than {MAX_FORMULA_SIZE} symbols (the "
                                     f"symbol at column {pos + 1} is one too many)", pos)


class _Parser:
    def __init__(self, text: str, atoms: Collection[str] | None, formalism: Formalism | None):
        self.text = text
        self.atoms = atoms
        self.formalism = formalism
        self.toks = _tokenize(text)
        _check_size(self.toks)
        self.i = 0

    def error(self, what: str, pos: int, detail: str = "") -> LTLSyntaxError:
        """``<what> at column <pos + 1><detail>``, with the caret under ``pos``."""
        return LTLSyntaxError(f"{what} at column {pos + 1}{detail}", pos, self.text)

    def check_operator(self, op: str, pos: int) -> None:
        if self.formalism is not None and not self.formalism.allows(op):
            raise self.error(f"operator {op!r} is not enabled by {self.formalism}", pos)

    def expression(self, min_prec: int) -> Formula:
        left = self.operand()
        while True:
            kind, op, pos = self.toks[self.i]
            if kind != "binary" or PRECEDENCE[op] < min_prec:
                return left
            self.i += 1
            nxt = self.toks[self.i]
            if nxt[0] in ("end", ")", "binary"):
                what = f"unexpected {_describe(nxt[0], nxt[1])}"
                raise self.error(what, nxt[2], f" (operand of {op!r} missing)")
            right = self.expression(PRECEDENCE[op] + (0 if op in RIGHT_ASSOC else 1))
            left = Formula(op, (left, right))

    def operand(self) -> Formula:
        kind, value, pos = self.toks[self.i]
        self.i += 1
        if kind == "unary":
            self.check_operator(value, pos)
            nxt = self.toks[self.i]
            if nxt[0] in ("end", ")", "binary"):
                raise self.error(
                    f"unexpected {_describe(nxt[0], nxt[1])}",
                    nxt[2],
                    f" (operand of {value!r} missing)",
                )
            return Formula(value, (self.operand(),))
        if kind == "(":
            inner = self.expression(0)
            k, v, p = self.toks[self.i]
            if k != ")":
                raise self.error(
                    f"unexpected {_describe(k, v)}", p, f" (expected ')' closing column {pos + 1})"
                )
            self.i += 1
            return inner
        if kind == "atom":
            if self.atoms is not None and value not in self.atoms:
                hint = ""
                if set(value) <= set("GFXU"):
                    hint = f" (separate operators with spaces: {' '.join(value)!r})"
                raise self.error(f"unknown atom {value!r}", pos, hint)
            return Formula(value)
        if kind == "const":
            return Formula(value)
        detail = " (expected an atom, unary operator or '(')"
        raise self.error(f"unexpected {_describe(kind, value)}", pos, detail)

    def parse(self) -> Formula:
        if not self.text.strip():
            raise LTLSyntaxError("empty formula", 0, self.text)
        f = self.expression(0)
        kind, value, pos = self.toks[self.i]
        if kind != "end":
            detail = " (expected a binary operator or end of input)"
            raise self.error(f"unexpected {_describe(kind, value)}", pos, detail)
        return f


def parse(
    text: str,
    atoms: Collection[str] | None = PROPOSITIONS,
    formalism: Formalism | None = None,
) -> Formula:
    """Parse infix text into a formula; raise ``LTLSyntaxError`` naming the faulty column.

    ``atoms``: allowed proposition names (default ``PROPOSITIONS``; ``None`` allows any
    identifier).  ``formalism``: if given, ``!``/``X`` must be enabled by it; if ``None``
    (default) every operator is accepted.

    >>> str(parse("G(apple|tree) & F flag"))
    'G (apple | tree) & F flag'
    """
    if not isinstance(text, str):
        raise TypeError(f"parse expects a str, got {type(text).__name__}")
    return _Parser(text, atoms, formalism).parse()


def from_rpn(
    tokens: Iterable[str],
    atoms: Collection[str] | None = PROPOSITIONS,
    formalism: Formalism | None = None,
) -> Formula:
    """Build a formula from post-order tokens; ``LTLSyntaxError.position`` is a token index.

    ``atoms`` and ``formalism`` as in ``parse`` (``atoms=None``: any identifier).
    """
    toks = list(tokens)
    text = " ".join(toks)
    offsets, col = [], 0
    for t in toks:
        offsets.append(col)
        col += len(t) + 1

    def error(message: str, i: int) -> LTLSyntaxError:
        return LTLSyntaxError(
            f"{message} at token {i}", i, text, offsets[i] if i < len(toks) else len(text)
        )

    if not toks:
        raise LTLSyntaxError("empty token sequence", 0, text)
    if len(toks) > MAX_FORMULA_SIZE:
        raise LTLSyntaxError(f"formula longer than {MAX_FORMULA_SIZE} symbols ({len(toks)} "
                             "tokens)", MAX_FORMULA_SIZE)
    stack: list[Formula] = []
    for i, tok in enumerate(toks):
        arity = ARITY.get(tok)
        if arity is None:
            if not isinstance(tok, str) or not tok or not (tok.replace("_", "a").isalnum()):
                raise error(f"unknown token {tok!r}", i)
            if tok not in CONSTANTS and atoms is not None and tok not in atoms:
                raise error(f"unknown atom {tok!r}", i)
            stack.append(Formula(tok))
            continue
        if formalism is not None and not formalism.allows(tok):
            raise error(f"operator {tok!r} is not enabled by {formalism}", i)
        if len(stack) < arity:
            raise error(f"operator {tok!r} needs {arity} operand(s), stack has {len(stack)}", i)
        if arity == 1:
            stack[-1] = Formula(tok, (stack[-1],))
        else:
            right = stack.pop()
            stack[-1] = Formula(tok, (stack[-1], right))
    if len(stack) != 1:
        raise error(f"{len(stack)} operands left after the last token (expected 1)", len(toks))
    return stack[0]
