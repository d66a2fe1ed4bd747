"""Plain-text tables (the CLI's and ``gripdb bench``'s), and markdown ones for the README."""

from __future__ import annotations


def printable(text: str) -> str:
    """``text`` with every character a terminal would act on (newlines, tabs, escape
    sequences, other control and format characters) written as its Python escape
    (``\\n``, ``\\x1b``, ``\\u202e``), so a name prints as one visible line.  JSON output
    escapes by itself and is not passed through this."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii")
                   for c in text)


def render_table(rows: list[dict], columns: list[str]) -> str:
    """``rows`` as aligned text columns under a header (numbers right-aligned)."""
    if not rows:
        return "(none)"
    cells = [[_cell(r.get(c)) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
    out = ["  ".join(c.ljust(w) for c, w in zip(columns, widths, strict=True)).rstrip()]
    out.append("  ".join("-" * w for w in widths))
    for row in cells:
        out.append("  ".join(v.rjust(w) if _numeric(v) else v.ljust(w)
                             for v, w in zip(row, widths, strict=True)).rstrip())
    return "\n".join(out)


def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:.3f}".rstrip("0").rstrip(".") if abs(v) < 1e6 else f"{v:.4g}"
    return "" if v is None else printable(str(v))


def _numeric(v: str) -> bool:
    try:
        float(v)
        return True
    except ValueError:
        return False


def markdown(table: list[dict]) -> str:
    """Rows of dicts as a markdown table (the bench scripts print these for the README)."""
    cols = list(table[0])
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    lines += ["| " + " | ".join(str(r[c]) for c in cols) + " |" for r in table]
    return "\n".join(lines)
