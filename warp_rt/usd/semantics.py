"""Semantic labels of prims, interned to small integer ids (0 = unlabelled).

Sources read on a prim (applied API schema or not, since assets often author the
attributes alone):

* UsdSemantics (``UsdSemantics.LabelsAPI``, multiple-apply): ``token[]
  semantics:labels:<taxonomy>``.
* The older Isaac Sim ``SemanticsAPI:<instance>``: ``string
  semantic:<instance>:params:semanticType`` (the taxonomy, e.g. "class") and
  ``string semantic:<instance>:params:semanticData`` (the label).

Rules:

* Inheritance: a prim without labels takes the id of its nearest labelled ancestor
  (instance proxies walk up through their instance prim).
* Labels of all sources on one prim are merged per taxonomy (UsdSemantics first,
  then Isaac instances in name order; duplicates and blank labels dropped).
* One taxonomy is chosen: "class" if present, else the alphabetically first.
* The label string is the taxonomy's labels joined by "," (e.g. "car,vehicle"); a
  taxonomy other than "class" is prefixed: "shape:round".  Equal strings share an id.
* A prim whose labels are all blank counts as unlabelled (it inherits).
"""

from __future__ import annotations

from pxr import Sdf, Usd

from ..core.errors import StageError
from ..core.scene import WarningLog

LABELS_PREFIX = "semantics:labels:"
ISAAC_PREFIX = "semantic:"
ISAAC_TYPE_SUFFIX = ":params:semanticType"
ISAAC_DATA_SUFFIX = ":params:semanticData"
PREFERRED_TAXONOMY = "class"


def _strings(value, prim: Usd.Prim, attr_name: str) -> list[str]:
    """A token/string or token[]/string[] value as a list of stripped strings."""
    if value is None:
        return []
    if isinstance(value, str):
        return [value.strip()]
    try:
        items = list(value)
    except TypeError:
        items = None
    if items is None or not all(isinstance(v, str) for v in items):
        raise StageError(f"{prim.GetPath()}: {attr_name} must be token[] or string labels, got {value!r}")
    return [v.strip() for v in items]


class SemanticLabels:
    """Interns prim semantic labels; ``labels[id]`` is the label string of ``id``.

    Args:
        warnings: receives incomplete Isaac ``Semantics`` instances.
        time: time code to read the label attributes at.  At the default time code
            (and with the EarliestTime default), an attribute with time samples but
            no default value is read at its earliest sample, so animated labels are
            not lost when the stage is read unanimated.
    """

    def __init__(self, warnings: WarningLog, time: Usd.TimeCode = Usd.TimeCode.EarliestTime()) -> None:
        self._warnings = warnings
        self._time = time
        self._labels: list[str] = [""]
        self._ids: dict[str, int] = {"": 0}
        self._cache: dict[Sdf.Path, int] = {}

    @property
    def labels(self) -> tuple[str, ...]:
        """Label string per id; index 0 is "" (unlabelled)."""
        return tuple(self._labels)

    def id_for(self, prim: Usd.Prim) -> int:
        """Semantic id of ``prim`` (its own label, else its nearest labelled ancestor's, else 0)."""
        chain: list[Usd.Prim] = []
        result = 0
        current = prim
        while current and not current.IsPseudoRoot():
            path = current.GetPath()
            if path in self._cache:
                result = self._cache[path]
                break
            label = self.direct_label(current)
            if label is not None:
                result = self._intern(label)
                self._cache[path] = result
                break
            chain.append(current)
            current = current.GetParent()
        for p in chain:
            self._cache[p.GetPath()] = result
        return result

    def _get(self, attr: Usd.Attribute):
        if self._time.IsDefault() and attr.GetResolveInfo(self._time).GetSource() in (
            Usd.ResolveInfoSourceNone, Usd.ResolveInfoSourceFallback
        ):
            return attr.Get(Usd.TimeCode.EarliestTime())
        return attr.Get(self._time)

    def _intern(self, label: str) -> int:
        if label not in self._ids:
            self._ids[label] = len(self._labels)
            self._labels.append(label)
        return self._ids[label]

    def direct_label(self, prim: Usd.Prim) -> str | None:
        """The label string authored on ``prim`` itself, or None (see module rules)."""
        taxonomies = self.direct_taxonomies(prim)
        if not taxonomies:
            return None
        taxonomy = PREFERRED_TAXONOMY if PREFERRED_TAXONOMY in taxonomies else sorted(taxonomies)[0]
        joined = ",".join(taxonomies[taxonomy])
        return joined if taxonomy == PREFERRED_TAXONOMY else f"{taxonomy}:{joined}"

    def direct_taxonomies(self, prim: Usd.Prim) -> dict[str, list[str]]:
        """taxonomy -> non-blank labels authored on ``prim`` (both APIs merged, in order)."""
        merged: dict[str, list[str]] = {}

        def add(taxonomy: str, labels: list[str]) -> None:
            bucket = merged.setdefault(taxonomy, [])
            for label in labels:
                if label and label not in bucket:
                    bucket.append(label)

        isaac: dict[str, dict[str, Usd.Attribute]] = {}
        for attr in prim.GetAttributes():
            name = attr.GetName()
            if name.startswith(LABELS_PREFIX):
                add(name[len(LABELS_PREFIX):], _strings(self._get(attr), prim, name))
            elif name.startswith(ISAAC_PREFIX):
                for suffix, key in ((ISAAC_TYPE_SUFFIX, "type"), (ISAAC_DATA_SUFFIX, "data")):
                    if name.endswith(suffix):
                        instance = name[len(ISAAC_PREFIX):-len(suffix)]
                        isaac.setdefault(instance, {})[key] = attr
        for instance in sorted(isaac):
            fields = isaac[instance]
            if "type" not in fields or "data" not in fields:
                self._warnings.add("incomplete Semantics API instance (needs semanticType and semanticData; ignored)",
                                   f"{prim.GetPath()}:{instance}")
                continue
            types = _strings(self._get(fields["type"]), prim, fields["type"].GetName())
            data = _strings(self._get(fields["data"]), prim, fields["data"].GetName())
            taxonomy = types[0] if types and types[0] else PREFERRED_TAXONOMY
            add(taxonomy, data)
        return {t: labels for t, labels in merged.items() if labels and t}
