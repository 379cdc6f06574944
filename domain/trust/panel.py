"""Several instructors and a trust model in a learner's place: the robot chooses whom to ask.

A :class:`Panel` is the place's instructor (``domain.step.Chooser``). At each step it is told the
step's reward, the outcome of the advice asked at the step before (if any: the cell looked at is
the one that instructor suggested), which the model observes; when the step asks, the model
chooses whom, with the step's own generator (``StepDraws.trust_rng``), and that instructor is
asked. The step's record names who was asked (``asked_instructor``) and holds every instructor's
trust after the step (``trust``: label -> mean, low, high). Rebuilt by :meth:`Panel.replay` of
the records, a panel continues as the uninterrupted one would.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import Any

from domain.errors import Invalid
from domain.trust import make_model
from domain.trust.base import TrustModel

#: a step's consultation: who was asked (None: nobody), and every instructor's trust
Consulted = tuple[str | None, dict[str, dict[str, float]]]


class Panel:
    """The instructors (label -> instructor, in order) and the trust model that chooses among them."""

    def __init__(self, members: Mapping[str, Any], model: TrustModel) -> None:
        if len(members) < 2:
            raise ValueError("a panel chooses among two instructors or more")
        if model.n != len(members):
            raise ValueError(f"the trust model follows {model.n} instructors, the panel has {len(members)}")
        self.members, self.labels, self.model = dict(members), list(members), model
        self.pending: int | None = None  #: whom the last step asked: its outcome comes with the next
        self.steps_done = 0
        self._last: tuple[int, Consulted] | None = None

    def consult(self, step: int, reward: int, asks: bool, draws: Any) -> Consulted:
        """Step ``step``'s consultation: its reward observed as the outcome of the advice before, and
        whom it asks (when ``asks``) chosen with ``draws.trust_rng()``. The same step again gives the
        same answer (a step taken again changes nothing)."""
        if self._last is not None and self._last[0] == step:
            return self._last[1]
        if step != self.steps_done + 1:
            raise ValueError(f"the panel was consulted at step {self.steps_done}, not {step - 1}: steps out of order")
        if self.pending is not None:
            self.model.observe(self.pending, reward > 0)
            self.pending = None
        asked = None
        if asks:
            self.pending = self.model.choose(draws.trust_rng(), step)
            asked = self.labels[self.pending]
        trust = {label: t.as_dict() for label, t in zip(self.labels, self.model.trust())}
        self.steps_done = step
        self._last = (step, (asked, trust))
        return asked, trust

    def instructor(self, label: str) -> Any:
        return self.members[label]

    def replay(self, records: Iterable[Any], draws_of: Callable[[int], Any]) -> None:
        """Consult again for recorded steps (a resumed session), checking each asked whom its record says."""
        for record in records:
            asked, _ = self.consult(record.step, record.reward, record.asked, draws_of(record.step))
            if asked != record.asked_instructor:
                raise ValueError(f"step {record.step} asked {record.asked_instructor!r}, but the trust model "
                                 f"{self.model.name} chooses {asked!r}: the records are not this panel's")


def panel_entries(instructors: Iterable[Any]) -> list[dict[str, Any]]:
    """A choosing session's instructors as ``{"name", "label", "params"}`` (a plain name, a mapping, or
    an object with those attributes); Invalid when two share a label or there are fewer than two."""
    entries = []
    for entry in instructors:
        if isinstance(entry, str):
            entry = {"name": entry}
        elif not isinstance(entry, Mapping):
            entry = {"name": entry.name, "label": entry.label, "params": entry.params}
        entries.append({"name": entry["name"], "label": entry.get("label") or entry["name"],
                        "params": dict(entry.get("params") or {})})
    labels = [e["label"] for e in entries]
    twice = sorted({label for label in labels if labels.count(label) > 1})
    if twice:
        raise Invalid(f"the instructors' labels must be distinct: {twice[0]!r} names two (give each a label)")
    if len(entries) < 2:
        raise Invalid(f"a choosing session needs two instructors or more, got {len(entries)}")
    return entries


def build_panel(entries: Iterable[Mapping[str, Any]], trust_model: Mapping[str, Any],
                instructor: Callable[[str, dict[str, Any]], Any]) -> Panel:
    """The panel of ``entries`` (:func:`panel_entries`' shape), each made by ``instructor(name, params)``,
    and its model from ``trust_model`` (``{"name", "params"}``)."""
    entries = list(entries)
    model = make_model(trust_model["name"], len(entries), trust_model.get("params"))
    return Panel({e["label"]: instructor(e["name"], e["params"]) for e in entries}, model)
