"""Semantic labels: UsdSemantics LabelsAPI and the older Isaac Semantics API."""

from __future__ import annotations

import pytest
from pxr import Sdf, Usd, UsdGeom, UsdSemantics

from warp_rt.core.errors import StageError
from warp_rt.core.scene import WarningLog
from warp_rt.usd.semantics import SemanticLabels


def label_of(sem, prim):
    """Label string of ``prim`` (id first: ``labels`` is a snapshot tuple)."""
    index = sem.id_for(prim)
    return sem.labels[index]


def labels_api(prim, taxonomy, labels):
    UsdSemantics.LabelsAPI.Apply(prim, taxonomy).CreateLabelsAttr(labels)


def isaac(prim, instance, semantic_type, data):
    prim.CreateAttribute(f"semantic:{instance}:params:semanticType", Sdf.ValueTypeNames.String).Set(semantic_type)
    prim.CreateAttribute(f"semantic:{instance}:params:semanticData", Sdf.ValueTypeNames.String).Set(data)


def test_inheritance_nearest_ancestor_wins():
    stage = Usd.Stage.CreateInMemory()
    car = UsdGeom.Xform.Define(stage, "/World/Car").GetPrim()
    body = UsdGeom.Mesh.Define(stage, "/World/Car/Body").GetPrim()
    wheel = UsdGeom.Xform.Define(stage, "/World/Car/Wheel").GetPrim()
    tyre = UsdGeom.Mesh.Define(stage, "/World/Car/Wheel/Tyre").GetPrim()
    ground = UsdGeom.Mesh.Define(stage, "/World/Ground").GetPrim()
    labels_api(car, "class", ["car"])
    labels_api(wheel, "class", ["wheel"])
    sem = SemanticLabels(WarningLog())
    ids = {p: sem.id_for(stage.GetPrimAtPath(p)) for p in
           ("/World/Ground", "/World/Car/Wheel/Tyre", "/World/Car/Body", "/World/Car", "/World/Car/Wheel")}
    assert ids["/World/Ground"] == 0
    assert sem.labels[0] == ""
    assert sem.labels[ids["/World/Car/Body"]] == "car"  # ids were computed first
    assert ids["/World/Car"] == ids["/World/Car/Body"]
    assert sem.labels[ids["/World/Car/Wheel/Tyre"]] == "wheel"
    assert ids["/World/Car/Wheel"] == ids["/World/Car/Wheel/Tyre"] != ids["/World/Car/Body"]
    assert sorted(sem.labels) == ["", "car", "wheel"]
    assert sem.id_for(body) == ids["/World/Car/Body"] and sem.id_for(tyre) == ids["/World/Car/Wheel"]
    assert sem.id_for(ground) == 0


def test_isaac_semantics_api_and_merge():
    stage = Usd.Stage.CreateInMemory()
    a = UsdGeom.Mesh.Define(stage, "/A").GetPrim()
    b = UsdGeom.Mesh.Define(stage, "/B").GetPrim()
    c = UsdGeom.Mesh.Define(stage, "/C").GetPrim()
    isaac(a, "Semantics", "class", "tree")
    labels_api(b, "class", ["car"])
    isaac(b, "Semantics_b", "class", "vehicle")
    isaac(b, "Semantics_a", "class", "car")  # duplicate of the LabelsAPI label: dropped
    isaac(c, "Semantics", "class", "tree")
    sem = SemanticLabels(WarningLog())
    assert label_of(sem, a) == "tree"
    assert label_of(sem, b) == "car,vehicle"
    assert sem.id_for(c) == sem.id_for(a)  # same string, same id


def test_taxonomy_choice():
    stage = Usd.Stage.CreateInMemory()
    both = UsdGeom.Mesh.Define(stage, "/Both").GetPrim()
    other = UsdGeom.Mesh.Define(stage, "/Other").GetPrim()
    labels_api(both, "shape", ["round"])
    labels_api(both, "class", ["ball"])
    labels_api(other, "material", ["steel"])
    labels_api(other, "color", ["red", "dark"])
    sem = SemanticLabels(WarningLog())
    assert label_of(sem, both) == "ball"  # "class" preferred
    assert label_of(sem, other) == "color:red,dark"  # else alphabetically first, prefixed


def test_blank_labels_inherit_and_unapplied_attribute_counts():
    stage = Usd.Stage.CreateInMemory()
    parent = UsdGeom.Xform.Define(stage, "/P").GetPrim()
    child = UsdGeom.Mesh.Define(stage, "/P/C").GetPrim()
    labels_api(parent, "class", ["table"])
    labels_api(child, "class", ["", "  "])
    raw = UsdGeom.Mesh.Define(stage, "/Raw").GetPrim()
    raw.CreateAttribute("semantics:labels:class", Sdf.ValueTypeNames.TokenArray).Set(["lamp"])
    sem = SemanticLabels(WarningLog())
    assert label_of(sem, child) == "table"
    assert label_of(sem, raw) == "lamp"


def test_instance_proxies_inherit_from_instance():
    stage = Usd.Stage.CreateInMemory()
    proto = UsdGeom.Xform.Define(stage, "/Proto").GetPrim()
    UsdGeom.Mesh.Define(stage, "/Proto/Leaf")
    for name, label in (("I1", "oak"), ("I2", "pine")):
        inst = UsdGeom.Xform.Define(stage, f"/{name}").GetPrim()
        inst.GetReferences().AddInternalReference(proto.GetPath())
        inst.SetInstanceable(True)
        labels_api(inst, "class", [label])
    sem = SemanticLabels(WarningLog())
    leaves = {}
    for prim in stage.Traverse(Usd.TraverseInstanceProxies()):
        if prim.GetName() == "Leaf" and prim.IsInstanceProxy():
            leaves[str(prim.GetPath())] = label_of(sem, prim)
    assert leaves == {"/I1/Leaf": "oak", "/I2/Leaf": "pine"}


def test_bad_label_type_raises_and_incomplete_isaac_warns():
    stage = Usd.Stage.CreateInMemory()
    bad = UsdGeom.Mesh.Define(stage, "/Bad").GetPrim()
    bad.CreateAttribute("semantics:labels:class", Sdf.ValueTypeNames.Float).Set(3.0)
    half = UsdGeom.Mesh.Define(stage, "/Half").GetPrim()
    half.CreateAttribute("semantic:S:params:semanticType", Sdf.ValueTypeNames.String).Set("class")
    warnings = WarningLog()
    sem = SemanticLabels(warnings)
    with pytest.raises(StageError, match="/Bad: semantics:labels:class"):
        sem.id_for(bad)
    assert sem.id_for(half) == 0
    assert list(warnings.entries.values()) == [["/Half:S"]]


def test_time_sampled_labels_read_at_earliest_time():
    stage = Usd.Stage.CreateInMemory()
    prim = UsdGeom.Mesh.Define(stage, "/M").GetPrim()
    attr = UsdSemantics.LabelsAPI.Apply(prim, "class").CreateLabelsAttr()
    attr.Set(["early"], 1.0)
    attr.Set(["late"], 10.0)
    sem = SemanticLabels(WarningLog())
    assert label_of(sem, prim) == "early"
    sem10 = SemanticLabels(WarningLog(), time=Usd.TimeCode(10.0))
    assert label_of(sem10, prim) == "late"
    default = SemanticLabels(WarningLog(), time=Usd.TimeCode.Default())  # no default value: earliest sample
    assert label_of(default, prim) == "early"
