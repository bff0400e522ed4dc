"""Case-file keys: each key's type, unit, default, documentation and the checks of its value."""
import dataclasses
import math

REQUIRED = object()


class CaseError(ValueError):
    """A case file that cannot be run; the message names the file, the key and the value."""


@dataclasses.dataclass(frozen=True)
class Key:
    name: str
    kind: type | tuple
    default: object
    unit: str
    doc: str
    positive: bool = False
    non_negative: bool = False
    choices: tuple = ()
    ascending: bool = False  # a list whose values must not decrease
    size: int = 0  # a list of exactly this many values (0: any number)

    def check(self, value):
        """The problem with `value` for this key, or None."""
        kinds = self.kind if isinstance(self.kind, tuple) else (self.kind,)
        if isinstance(value, bool) and bool not in kinds:
            return f"expected {self._kind_name()}, got a boolean"
        if float in kinds and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kinds):
            return f"expected {self._kind_name()}, got {type(value).__name__}"
        if isinstance(value, list):
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                return "expected a list of numbers"
            if self.size and len(value) != self.size:
                return f"expected a list of {self.size} numbers"
            if self.ascending and any(b < a for a, b in zip(value, value[1:])):
                return "must not decrease (equal values leave a rank an empty slab)"
        if self.choices and value not in self.choices:
            return f"must be one of {', '.join(map(repr, self.choices))}"
        if isinstance(value, float) and not math.isfinite(value):
            return "must be finite"
        if self.positive and isinstance(value, (int, float)) and not value > 0:
            return "must be > 0"
        if self.non_negative and isinstance(value, (int, float)) and value < 0:
            return "must be >= 0"
        return None

    def _kind_name(self):
        kinds = self.kind if isinstance(self.kind, tuple) else (self.kind,)
        names = {float: "a number", int: "an integer", str: "a string", bool: "true/false", list: "a list"}
        return " or ".join(names.get(k, k.__name__) for k in kinds)


def key_table(*keys: Key) -> dict[str, Key]:
    """The keys of one table by name, in the order given."""
    return {k.name: k for k in keys}
