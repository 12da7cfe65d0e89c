"""What a re-run found, file by file, and the verdict with its exit code."""

from __future__ import annotations

from dataclasses import dataclass, field

IDENTICAL, DIFFERS, NOT_CHECKED = 0, 1, 3  # exit codes: 2 is bad input (QuadrobustError)
NOTE = -1  # a line that informs and does not change the verdict

_WORDS = {IDENTICAL: "identical", DIFFERS: "differs", NOT_CHECKED: "not fully checked",
          NOTE: "note"}
_RANK = {NOTE: 0, IDENTICAL: 1, NOT_CHECKED: 2, DIFFERS: 3}


@dataclass
class Entry:
    outcome: int
    details: list[str] = field(default_factory=list)


class Report:
    """One entry per checked file (details of several checks of one file are joined)."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self.entries: dict[str, Entry] = {}
        self.not_compared: list[str] = []
        self.summary = ""  # what was re-run, for the verdict
        self.version_note = ""  # said when something differs

    def add(self, what: str, outcome: int, detail: str) -> None:
        entry = self.entries.get(what)
        if entry is None:
            self.entries[what] = Entry(outcome, [detail] if detail else [])
            return
        if _RANK[outcome] > _RANK[entry.outcome]:
            entry.outcome = outcome
        if detail and detail not in entry.details:
            entry.details.append(detail)

    def same(self, what: str, detail: str = "") -> None:
        self.add(what, IDENTICAL, detail)

    def differs(self, what: str, detail: str) -> None:
        self.add(what, DIFFERS, detail)

    def unchecked(self, what: str, detail: str) -> None:
        self.add(what, NOT_CHECKED, detail)

    def note(self, what: str, detail: str) -> None:
        self.add(what, NOTE, detail)

    def of(self, outcome: int) -> list[str]:
        return [w for w, e in self.entries.items() if e.outcome == outcome]

    @property
    def code(self) -> int:
        if self.of(DIFFERS):
            return DIFFERS
        if self.of(NOT_CHECKED):
            return NOT_CHECKED
        return IDENTICAL

    def lines(self) -> list[str]:
        out = [f"{what}: {_WORDS[e.outcome]}" + (f" ({'; '.join(e.details)})" if e.details else "")
               for what, e in self.entries.items()]
        if self.not_compared:
            out.append("not compared: " + "; ".join(self.not_compared))
        out.append(self.verdict())
        return out

    def verdict(self) -> str:
        code = self.code
        what = f" ({self.summary})" if self.summary else ""
        if code == DIFFERS:
            bad = self.of(DIFFERS)
            text = (f"verdict: re-run differs in {len(bad)} file(s): {_names(bad)}{what}; "
                    f"{self.version_note}")
            unchecked = self.of(NOT_CHECKED)
            if unchecked:
                text += f"; also not fully checked: {_names(unchecked)}"
            return text
        if code == NOT_CHECKED:
            bad = self.of(NOT_CHECKED)
            return (f"verdict: not fully checked: {len(bad)} item(s) could not be compared "
                    f"({_names(bad)}){what}; nothing that was compared differs, but the folder "
                    "is not shown to reproduce")
        return f"verdict: re-run identical, bit for bit{what}"


def _names(items: list[str], most: int = 8) -> str:
    shown = ", ".join(items[:most])
    return shown + (f" and {len(items) - most} more" if len(items) > most else "")
