"""Predict–observe–explain: a task's ``predict`` field, validated, and how a run decides
what was observed.

Two kinds of prediction, both decided by the run itself, never by a number written in
the lesson:

* a **number** with its unit and a tolerance, compared with a metric of ``summary.json``
  or a check's value::

      predict = { metric = "force_loop_bandwidth_rad_s", unit = "rad/s", rel_tol = 0.15 }
      predict = { check = "force settles", unit = "mN", scale = 1000.0, abs_tol = 5.0 }

  (the observed value is ``scale`` × the metric; right when
  |prediction − observed| ≤ max(abs_tol, rel_tol·|observed|));

* a **choice** among options, each with a condition on the run; the option whose
  condition holds is what was observed::

      [[lesson.tasks.predict.options]]
      label = "F̂ runs away: the run diverges"
      when  = { status = "diverged" }
      [[lesson.tasks.predict.options]]
      label = "F̂ settles on F, only more slowly"
      when  = [{ status = "completed" }, { metric = "estimate_max_error", max = 0.1 }]
      [[lesson.tasks.predict.options]]
      label = "something else"
      otherwise = true            # at most one: holds when no other option does

  A condition is one table (a list of tables: all must hold) with one subject —
  ``metric = "<name>"`` (with ``min`` and/or ``max``), ``check = "<name>"`` (with
  ``passed = true|false`` and/or ``min``/``max`` on its value) or ``status =
  "completed"|"diverged"``.

:func:`parse_prediction` validates a ``predict`` table (a one-line
:class:`~afe_lab.errors.ConfigError` naming the file and the key);
:func:`observe` reads what a run's summary shows; :func:`parse_answer` turns what a
student typed into a prediction (the lab and the predictions file call it).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..errors import ConfigError

#: The keys of a ``predict`` table, of one option, of one condition.
NUMBER_KEYS = {"metric", "check", "unit", "scale", "rel_tol", "abs_tol"}
CHOICE_KEYS = {"options"}
OPTION_KEYS = {"label", "when", "otherwise"}
CONDITION_KEYS = {"metric", "check", "status", "min", "max", "passed"}
STATUSES = ("completed", "diverged")
LETTERS = "abcdefghijklmnopqrstuvwxyz"


@dataclass
class Condition:
    """One condition on a run: its metric/check value within [min, max], a check passed
    (or not), or the run's status."""

    metric: str = ""
    check: str = ""
    status: str = ""
    min: float | None = None
    max: float | None = None
    passed: bool | None = None

    def holds(self, summary: Mapping[str, Any]) -> bool:
        """Whether a run (summary.json's dict) satisfies this condition."""
        if self.status:
            return summary.get("status") == self.status
        value: Any
        if self.metric:
            value = (summary.get("metrics") or {}).get(self.metric)
        else:
            check = _check(summary, self.check)
            if check is None:
                return False
            if self.passed is not None and bool(check.get("passed")) != self.passed:
                return False
            if self.min is None and self.max is None:
                return True
            value = check.get("value")
        if not isinstance(value, int | float) or not math.isfinite(float(value)):
            return False
        if self.min is not None and value < self.min:
            return False
        return not (self.max is not None and value > self.max)

    def describe(self) -> str:
        """The condition in words (for the instructor notes and the worksheet)."""
        if self.status:
            return f"the run {self.status}"
        subject = f"metric {self.metric}" if self.metric else f"check {self.check!r}"
        parts = []
        if self.passed is not None:
            parts.append("passes" if self.passed else "fails")
        if self.min is not None and self.max is not None:
            parts.append(f"in [{self.min:g}, {self.max:g}]")
        elif self.min is not None:
            parts.append(f"≥ {self.min:g}")
        elif self.max is not None:
            parts.append(f"≤ {self.max:g}")
        return f"{subject} {' and '.join(parts)}"


@dataclass
class Option:
    """One answer of a choice; observed when all its conditions hold (``otherwise``:
    when no other option's do)."""

    label: str
    when: list[Condition] = field(default_factory=list)
    otherwise: bool = False

    def holds(self, summary: Mapping[str, Any]) -> bool:
        return bool(self.when) and all(c.holds(summary) for c in self.when)


@dataclass
class Prediction:
    """What a task asks the student to predict before the run.

    ``kind`` "number": ``metric`` or ``check`` (its value), ``unit``, ``scale``,
    ``rel_tol``/``abs_tol``; "choice": ``options``.
    """

    kind: str
    metric: str = ""
    check: str = ""
    unit: str = ""
    scale: float = 1.0
    rel_tol: float = 0.0
    abs_tol: float = 0.0
    options: list[Option] = field(default_factory=list)

    @property
    def source(self) -> str:
        """Where the observed value comes from, in words."""
        if self.kind == "choice":
            return "the option whose condition the run meets"
        return f"metric {self.metric}" if self.metric else f"the value of check {self.check!r}"

    def tolerance_text(self) -> str:
        """"±15 %", "±5 rad/s" or "±5 rad/s or ±15 %" (whichever is larger)."""
        parts = []
        if self.abs_tol > 0:
            parts.append(f"±{self.abs_tol:g}{(' ' + self.unit) if self.unit else ''}")
        if self.rel_tol > 0:
            parts.append(f"±{100 * self.rel_tol:g} %")
        return " or ".join(parts)

    def option_key(self, index: int) -> str:
        """The letter of option ``index`` (a, b, c, …)."""
        return LETTERS[index]


def _check(summary: Mapping[str, Any], name: str) -> Mapping[str, Any] | None:
    for c in summary.get("checks") or []:
        if c.get("name") == name:
            return c
    return None


def _number(value: Any, key: str, file: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
            float(value)):
        raise ConfigError(key, f"must be a finite number, got {value!r}", file)
    return float(value)


def _name(value: Any, key: str, file: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ConfigError(key, f"must be a non-empty string, got {value!r}", file)
    return value


def _unknown(table: Mapping[str, Any], allowed: set[str], key: str, file: str) -> None:
    for name in table:
        if name not in allowed:
            raise ConfigError(f"{key}.{name}", f"unknown key; valid: {sorted(allowed)}", file)


def _condition(spec: Any, key: str, file: str, check_names: set[str]) -> Condition:
    if not isinstance(spec, dict) or not spec:
        raise ConfigError(key, 'must be a table, e.g. { metric = "force_rms_error", max = 0.3 }',
                          file)
    _unknown(spec, CONDITION_KEYS, key, file)
    subjects = [k for k in ("metric", "check", "status") if k in spec]
    if len(subjects) != 1:
        raise ConfigError(key, "needs exactly one of 'metric', 'check' or 'status', got "
                          f"{subjects or 'none'}", file)
    cond = Condition()
    subject = subjects[0]
    if subject == "status":
        if spec["status"] not in STATUSES:
            raise ConfigError(f"{key}.status", f"must be one of {list(STATUSES)}, got "
                              f"{spec['status']!r}", file)
        extra = [k for k in ("min", "max", "passed") if k in spec]
        if extra:
            raise ConfigError(f"{key}.{extra[0]}", "a status condition takes no bounds", file)
        cond.status = spec["status"]
        return cond
    for bound in ("min", "max"):
        if bound in spec:
            setattr(cond, bound, _number(spec[bound], f"{key}.{bound}", file))
    if cond.min is not None and cond.max is not None and cond.min > cond.max:
        raise ConfigError(f"{key}.max", f"must be ≥ min ({cond.min:g})", file)
    if subject == "metric":
        cond.metric = _name(spec["metric"], f"{key}.metric", file)
        if "passed" in spec:
            raise ConfigError(f"{key}.passed", "only a check passes or fails; a metric "
                              "takes min and/or max", file)
        if cond.min is None and cond.max is None:
            raise ConfigError(key, f"a condition on metric {cond.metric!r} needs min and/or "
                              "max", file)
        return cond
    cond.check = _name(spec["check"], f"{key}.check", file)
    if cond.check not in check_names:
        raise ConfigError(f"{key}.check", f"no check named {cond.check!r}; checks: "
                          f"{sorted(check_names)}", file)
    if "passed" in spec:
        if not isinstance(spec["passed"], bool):
            raise ConfigError(f"{key}.passed", f"must be true or false, got "
                              f"{spec['passed']!r}", file)
        cond.passed = spec["passed"]
    if cond.passed is None and cond.min is None and cond.max is None:
        raise ConfigError(key, f"a condition on check {cond.check!r} needs passed = "
                          "true/false, or min and/or max on its value", file)
    return cond


def _option(spec: Any, key: str, file: str, check_names: set[str]) -> Option:
    if not isinstance(spec, dict):
        raise ConfigError(key, "must be a table { label = …, when = { … } }", file)
    _unknown(spec, OPTION_KEYS, key, file)
    option = Option(label=_name(spec.get("label"), f"{key}.label", file))
    otherwise = spec.get("otherwise", False)
    if not isinstance(otherwise, bool):
        raise ConfigError(f"{key}.otherwise", f"must be true or false, got {otherwise!r}", file)
    if otherwise:
        if "when" in spec:
            raise ConfigError(f"{key}.when", "an 'otherwise' option has no condition", file)
        option.otherwise = True
        return option
    when = spec.get("when")
    if when is None:
        raise ConfigError(f"{key}.when", "missing: the condition on the run that makes this "
                          "option the observed one (or otherwise = true)", file)
    specs = when if isinstance(when, list) else [when]
    if not specs:
        raise ConfigError(f"{key}.when", "must name at least one condition", file)
    option.when = [_condition(s, f"{key}.when" + (f"[{i}]" if isinstance(when, list) else ""),
                              file, check_names) for i, s in enumerate(specs)]
    return option


def parse_prediction(spec: Any, key: str, file: str, check_names: set[str]) -> Prediction:
    """A task's ``predict`` table, validated (``key`` is its dotted path in the file)."""
    if not isinstance(spec, dict) or not spec:
        raise ConfigError(key, 'must be a table: { metric = "…", unit = "…", rel_tol = 0.1 } '
                          "or { options = [ … ] }", file)
    if "options" in spec:
        _unknown(spec, CHOICE_KEYS, key, file)
        options = spec["options"]
        if not isinstance(options, list) or len(options) < 2:
            raise ConfigError(f"{key}.options", "must list at least two options", file)
        if len(options) > len(LETTERS):
            raise ConfigError(f"{key}.options", f"at most {len(LETTERS)} options", file)
        parsed = [_option(o, f"{key}.options[{i}]", file, check_names)
                  for i, o in enumerate(options)]
        labels = [o.label.strip().lower() for o in parsed]
        dup = {x for x in labels if labels.count(x) > 1}
        if dup:
            raise ConfigError(f"{key}.options", f"repeated label {sorted(dup)[0]!r}", file)
        if sum(o.otherwise for o in parsed) > 1:
            raise ConfigError(f"{key}.options", "at most one option may be 'otherwise'", file)
        return Prediction(kind="choice", options=parsed)
    _unknown(spec, NUMBER_KEYS, key, file)
    subjects = [k for k in ("metric", "check") if k in spec]
    if len(subjects) != 1:
        raise ConfigError(key, "a number prediction needs exactly one of 'metric' (a metric "
                          "of summary.json) or 'check' (a check's value); a choice needs "
                          "'options'", file)
    pred = Prediction(kind="number")
    if "metric" in spec:
        pred.metric = _name(spec["metric"], f"{key}.metric", file)
    else:
        pred.check = _name(spec["check"], f"{key}.check", file)
        if pred.check not in check_names:
            raise ConfigError(f"{key}.check", f"no check named {pred.check!r}; checks: "
                              f"{sorted(check_names)}", file)
    unit = spec.get("unit", "")
    if not isinstance(unit, str):
        raise ConfigError(f"{key}.unit", f"must be a string, got {unit!r}", file)
    pred.unit = unit
    pred.scale = _number(spec.get("scale", 1.0), f"{key}.scale", file)
    if pred.scale == 0.0:
        raise ConfigError(f"{key}.scale", "must not be 0", file)
    for tol in ("rel_tol", "abs_tol"):
        if tol in spec:
            value = _number(spec[tol], f"{key}.{tol}", file)
            if value < 0:
                raise ConfigError(f"{key}.{tol}", f"must be ≥ 0, got {value:g}", file)
            setattr(pred, tol, value)
    if pred.rel_tol <= 0 and pred.abs_tol <= 0:
        raise ConfigError(key, "needs a tolerance: rel_tol (a fraction, 0.1 = 10 %) and/or "
                          "abs_tol (in its unit)", file)
    if pred.rel_tol >= 1:
        raise ConfigError(f"{key}.rel_tol", f"is a fraction (0.1 = 10 %), got {pred.rel_tol:g}",
                          file)
    return pred


@dataclass
class Observation:
    """What a run showed for a prediction: ``value`` (a number in the prediction's unit,
    or the observed option's label; None when the run does not decide it) and why not."""

    value: float | str | None
    text: str
    problem: str = ""
    option: int | None = None


def observe(pred: Prediction, summary: Mapping[str, Any]) -> Observation:
    """What the run (summary.json's dict) shows for ``pred``."""
    if pred.kind == "choice":
        held = [i for i, o in enumerate(pred.options) if not o.otherwise and o.holds(summary)]
        if not held:
            held = [i for i, o in enumerate(pred.options) if o.otherwise]
        if len(held) == 1:
            i = held[0]
            label = pred.options[i].label
            return Observation(label, f"({pred.option_key(i)}) {label}", option=i)
        if not held:
            return Observation(None, "—", "the run meets none of the options' conditions")
        keys = ", ".join(f"({pred.option_key(i)})" for i in held)
        return Observation(None, "—", f"the run meets the conditions of options {keys}")
    if pred.metric:
        metrics = summary.get("metrics") or {}
        if pred.metric not in metrics:
            return Observation(None, "—", f"metric {pred.metric!r} is not in this run's "
                               "summary (is its family in metrics.extra?)")
        raw = metrics[pred.metric]
    else:
        check = _check(summary, pred.check)
        if check is None:
            return Observation(None, "—", f"check {pred.check!r} is not in this run's summary")
        raw = check.get("value")
    if not isinstance(raw, int | float) or isinstance(raw, bool) or not math.isfinite(raw):
        return Observation(None, "—", f"{pred.source} was not measured in this run (no "
                           "finite value)")
    value = pred.scale * float(raw)
    return Observation(value, format_number(value, pred.unit))


def is_right(pred: Prediction, answer: float | str, observed: Observation) -> bool | None:
    """Whether the student's (parsed) answer matches what the run showed; None when the
    run does not decide it."""
    if observed.value is None:
        return None
    if pred.kind == "choice":
        return observed.option is not None and answer == pred.options[observed.option].label
    if not isinstance(answer, float) or not isinstance(observed.value, float):
        return False  # a label for a number: parse_answer never gives one
    allowed = max(pred.abs_tol, pred.rel_tol * abs(observed.value))
    return abs(answer - observed.value) <= allowed * (1 + 1e-12)


def format_number(value: float, unit: str = "") -> str:
    """A value to 4 significant digits with its unit."""
    text = f"{value:.4g}"
    return f"{text} {unit}" if unit else text


def parse_answer(pred: Prediction, value: Any, key: str, file: str | None = None
                 ) -> float | str:
    """What a student typed, as a prediction: a number (a number, or a string "200" or
    "200 rad/s" in the prediction's unit) or an option's label (given as its label, its
    letter "b" or its 1-based number 2).  ConfigError (naming ``key``) otherwise; the
    value is untrusted (a browser may send it)."""
    if pred.kind == "choice":
        labels = [o.label for o in pred.options]
        valid = f"one of {[pred.option_key(i) for i in range(len(labels))]} or an option's label"
        if isinstance(value, int) and not isinstance(value, bool):
            if 1 <= value <= len(labels):
                return labels[value - 1]
            raise ConfigError(key, f"option number {value} out of range 1–{len(labels)}", file)
        if not isinstance(value, str) or not value.strip():
            raise ConfigError(key, f"must be {valid}, got {value!r}", file)
        whole = value.strip().lower()
        low = whole.strip("()").strip()  # "(b)" is "b"; a label keeps its parentheses
        if len(low) == 1 and low in LETTERS[: len(labels)]:
            return labels[LETTERS.index(low)]
        for label in labels:
            if label.strip().lower() in (whole, low):
                return label
        raise ConfigError(key, f"must be {valid}, got {value!r}", file)
    if isinstance(value, bool):
        raise ConfigError(key, f"must be a number, got {value!r}", file)
    if isinstance(value, int | float):
        number = float(value)
    elif isinstance(value, str) and value.strip() and len(value) < 100:
        head, _, unit = value.strip().partition(" ")
        try:
            number = float(head)
        except ValueError:
            raise ConfigError(key, f"must be a number, got {value!r}", file) from None
        if unit.strip() and unit.strip() != pred.unit:
            raise ConfigError(key, f"unit {unit.strip()!r} is not the task's unit "
                              f"{pred.unit!r}; give the number in {pred.unit or 'no unit'}",
                              file)
    else:
        raise ConfigError(key, f"must be a number, got {value!r}", file)
    if not math.isfinite(number):
        raise ConfigError(key, f"must be a finite number, got {value!r}", file)
    return number
