"""A check's result, and a report of them as text or JSON."""

from __future__ import annotations

import enum
import json
from collections.abc import Iterable
from dataclasses import asdict, dataclass


class Verdict(enum.StrEnum):
    PASS = "pass"
    FAIL = "fail"
    WARN = "warn"  # works, but not as configured or as expected
    SKIP = "skip"  # not configured, or an earlier check failed


@dataclass(frozen=True)
class Finding:
    check: str  # what was checked: "kobuki port", "dynamixel servos", ...
    verdict: Verdict
    detail: str  # what was found
    fix: str = ""  # what to do about it (empty when it passed)

    def line(self) -> str:
        text = f"{self.verdict.value.upper():<4}  {self.check}: {self.detail}"
        return text + (f"\n      fix: {self.fix}" if self.fix else "")


def passed(check: str, detail: str) -> Finding:
    return Finding(check, Verdict.PASS, detail)


def failed(check: str, detail: str, fix: str) -> Finding:
    return Finding(check, Verdict.FAIL, detail, fix)


def ok(findings: Iterable[Finding]) -> bool:
    return all(f.verdict is not Verdict.FAIL for f in findings)


def as_text(findings: list[Finding]) -> str:
    failures = sum(f.verdict is Verdict.FAIL for f in findings)
    summary = "all checks passed" if not failures else f"{failures} check(s) failed"
    return "\n".join([f.line() for f in findings] + [f"ease doctor: {summary}"])


def as_json(findings: list[Finding]) -> str:
    return json.dumps({"ok": ok(findings), "checks": [asdict(f) for f in findings]}, indent=2)
