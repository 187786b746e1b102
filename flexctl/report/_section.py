"""The report's building blocks: what a stage hands to the HTML writer.

A stage contributes one :class:`Section` through a function ``section_<stage>(result, ...)``
that only reads the stage's result objects.  A section is a title, a status, a list of
blocks (paragraphs, tables, figures) in page order, the blocks it puts on the page's
opening screen (``lead``: the requirements table, the key figure), and a JSON-ready
``metrics`` mapping.  Every table is also exported to ``metrics.json`` cell by cell
(:meth:`Table.export_rows`), so every number shown in a table of the page is in the JSON.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

__all__ = ["Paragraph", "Heading", "Table", "Cell", "Figure", "Section", "error_section",
           "skipped_section", "STATUSES", "COLLAPSE_ROWS"]

#: Tables longer than this are collapsed (``<details>``) under a one-line summary.
COLLAPSE_ROWS = 12

#: Section status -> meaning (shown as a badge).
STATUSES = {
    "ok": "computed",
    "pass": "all checks pass",
    "fail": "at least one check fails",
    "missing": "not verified: no measured value to judge",
    "error": "the stage raised an error",
    "skipped": "not run because an earlier stage did not produce its input",
}


@dataclass(frozen=True)
class Paragraph:
    """Plain text (escaped when written)."""

    text: str


@dataclass(frozen=True)
class Heading:
    """A sub-heading inside a section."""

    text: str


@dataclass(frozen=True)
class Cell:
    """A table cell shown as ``text`` (css class ``cls``: ``pass``, ``fail``, ``num``...) and exported
    to ``metrics.json`` as ``value``: e.g. a settling time that was never reached is ``None`` in the
    JSON and "never settled" on the page.  ``href``: a link target (a path relative to the page,
    e.g. a file of the export bundle) the text points to."""

    value: Any
    text: str
    cls: str = ""
    href: str = ""


@dataclass(frozen=True)
class Table:
    """A table of raw values; the writer formats them.

    Attributes
    ----------
    columns : tuple of str
        Column headings (with units).
    rows : tuple of tuple
        Cells: ``float`` / ``int`` (formatted with ``fmt``), ``str``, ``bool``
        (shown pass/fail), ``None`` (shown as an em dash), :class:`Cell`.
    caption : str
    id : str
        Identifier, unique within the page (``requirements`` for the requirements table).
    fmt : str
        Format spec of float cells (default ``.6g``).
    summary : str
        The line shown when the table is collapsed (default: the caption and the row count).
    collapse : bool or None
        Collapse under ``summary``; None: when longer than :data:`COLLAPSE_ROWS` rows.
    """

    columns: tuple[str, ...]
    rows: tuple[tuple[Any, ...], ...]
    caption: str = ""
    id: str = ""
    fmt: str = ".6g"
    summary: str = ""
    collapse: bool | None = None

    def __post_init__(self) -> None:
        for r in self.rows:
            if len(r) != len(self.columns):
                raise ValueError(f"table {self.id!r}: row {r!r} has {len(r)} cells, "
                                 f"expected {len(self.columns)}")

    @property
    def collapsed(self) -> bool:
        return len(self.rows) > COLLAPSE_ROWS if self.collapse is None else bool(self.collapse)

    def export_rows(self) -> list[list[Any]]:
        """The rows as ``metrics.json`` holds them (a :class:`Cell` by its value)."""
        return [[c.value if isinstance(c, Cell) else c for c in r] for r in self.rows]


@dataclass(frozen=True)
class Figure:
    """A figure: image bytes (or a path to the file) and its caption.

    ``mime``: ``image/png`` (default) or ``image/gif`` (an animation); ``alt``: the text a
    screen reader gives (default: the caption)."""

    name: str
    png: bytes | Path
    caption: str = ""
    mime: str = "image/png"
    alt: str = ""

    def data(self) -> bytes:
        """The image bytes."""
        return self.png.read_bytes() if isinstance(self.png, Path) else bytes(self.png)

    @property
    def extension(self) -> str:
        return self.mime.split("/", 1)[1]


Block = Paragraph | Heading | Table | Figure


@dataclass(frozen=True)
class Section:
    """One section of a design report.

    Attributes
    ----------
    key : str
        Key of this section in ``metrics.json`` (``plant``, ``convergence``, ...).
    title : str
    status : str
        One of :data:`STATUSES`.
    blocks : tuple
        :class:`Paragraph`, :class:`Table`, :class:`Figure` in page order.
    metrics : mapping
        JSON-ready numbers of the section (SI units, keys say the unit when not SI).
    lead : tuple
        Blocks shown on the page's opening screen, under the verdict, instead of in the
        section (the requirements table, the key figure).
    """

    key: str
    title: str
    status: str = "ok"
    blocks: tuple[Block, ...] = ()
    metrics: Mapping[str, Any] = field(default_factory=dict)
    lead: tuple[Block, ...] = ()

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"section {self.key!r}: status {self.status!r} must be one of "
                             + ", ".join(STATUSES))

    @property
    def tables(self) -> list[Table]:
        """Every table, the opening screen's first."""
        return [b for b in self.lead + self.blocks if isinstance(b, Table)]

    @property
    def figures(self) -> list[Figure]:
        """Every figure, the opening screen's first."""
        return [b for b in self.lead + self.blocks if isinstance(b, Figure)]


def error_section(key: str, title: str, exc: BaseException) -> Section:
    """A section for a stage that raised: the error type and message, one line."""
    msg = f"{type(exc).__name__}: {exc}".splitlines()[0] if str(exc) else type(exc).__name__
    return Section(key, title, "error", (Paragraph(f"This stage failed: {msg}"),),
                   {"status": "error", "error": msg})


def skipped_section(key: str, title: str, needs: Sequence[str]) -> Section:
    """A section not run because the stages it needs produced nothing."""
    reason = "needs the result of " + ", ".join(needs)
    return Section(key, title, "skipped", (Paragraph(f"Not run: {reason}."),),
                   {"status": "skipped", "reason": reason})
