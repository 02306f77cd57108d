"""Counting how many times the theorem conditions are judged (``check_conditions``'s ``_judge``)."""

from __future__ import annotations

import mjconsensus.scenarios.conditions as conditions


def counting_judgements(monkeypatch) -> list:
    """The names of the scenarios judged from now on, one entry a judgement."""
    judged: list = []
    real = conditions._judge

    def judge(sc):
        judged.append(sc.name)
        return real(sc)

    monkeypatch.setattr(conditions, "_judge", judge)
    return judged
