"""The record and summary schemas (``chaindyn.record_schema()``, ``contact_record_schema()``,
``summary_schema()``, ``contact_summary_schema()``, the core's ``Record::CHANNELS``,
``ContactRecord::CHANNELS`` and ``FIELDS``), and everything derived from them or checked
against them: a channel the schema lists is an attribute of ``SimulationRecord`` (or
``ContactRecord``) with the schema's shape and dtype, a key of ``to_dict()``, of
``run_batch``'s stacked dict and of an unpickled record, an attribute of the stub, in the
schema's order, whose doc gives its shape and unit and is the getter's doc, and a row of
docs/python.md's table; nothing else is. A record pickles as the core's state of the record
with its summary. The summary
dicts have the schema's keys, in its order, with values of its types, and docs/python.md lists
them. Adding a channel or a field is the one entry in the core: every check here follows."""

from __future__ import annotations

import ast
import pickle
import re
from pathlib import Path

import numpy as np
import pytest

import chaindyn

ROOT = Path(__file__).resolve().parents[2]
STUB = ROOT / "python" / "chaindyn" / "_chaindyn.pyi"
DOCS = ROOT / "docs" / "python.md"


@pytest.fixture(scope="module")
def run():
    sim, _ = chaindyn.load_scenario(str(ROOT / "examples" / "lift_patch.toml"))
    rec = sim.run(0.03)
    q0 = np.stack([rec.q[0], rec.q[0]])
    batch = sim.run_batch(q0, 0.02, threads=1)
    return sim, rec, batch


def shape_of(c, lead, n, arms=2):
    sizes = {"N12": n, "k": arms, "E": 6 * (arms - 1)}
    return tuple(lead) + tuple(sizes.get(d, d) for d in c["shape"])


def shape_text(c):
    dims = ["K"] + [str(d).replace("-", " − ") for d in c["shape"]]
    return "(K,)" if len(dims) == 1 else "(" + ", ".join(dims) + ")"


def names():
    return [c["name"] for c in chaindyn.record_schema()]


def test_the_schema_is_well_formed():
    schema = chaindyn.record_schema()
    assert [set(c) for c in schema] == [{"name", "shape", "dtype", "unit", "doc"}] * len(schema)
    assert len(set(names())) == len(schema) == 26
    for c in schema:
        assert c["dtype"] in ("float64", "uint8", "int64")
        assert all(d in ("N12", "k", "E") or (isinstance(d, int) and d > 0) for d in c["shape"]), c
        assert c["unit"] and c["doc"] and "\n" not in c["doc"], c
    for fields in (chaindyn.summary_schema(), chaindyn.contact_summary_schema()):
        assert len({f["name"] for f in fields}) == len(fields)
        for f in fields:
            assert f["dtype"] in ("int", "float", "str", "int or None", "float or None", "str or None"), f
            assert f["doc"] and "\n" not in f["doc"], f


def test_the_record_holds_exactly_the_schemas_channels_with_their_shapes_and_dtypes(run):
    sim, rec, batch = run
    n, k = rec.dof, len(rec)
    schema = chaindyn.record_schema()
    assert list(rec.to_dict()) == names()
    public = [a for a in dir(chaindyn.SimulationRecord) if not a.startswith("_")]
    methods = {"limit_counts", "summary", "to_dict", "dof", "arms", "f1", "f2"}
    assert sorted(set(public) - methods) == sorted(names())
    for c in schema:
        a = getattr(rec, c["name"])
        assert a.shape == shape_of(c, [k], n) and a.dtype == np.dtype(c["dtype"]), c["name"]
    # The stacked batch: the same names in the same order, with a leading B.
    assert list(batch) == names()
    for c in schema:
        assert batch[c["name"]].shape == shape_of(c, [2, len(batch["t"][0])], n) and batch[c["name"]].dtype == np.dtype(c["dtype"]), c["name"]
    # Unpickled: the same channels, bit for bit.
    back = pickle.loads(pickle.dumps(rec))
    assert list(back.to_dict()) == names()
    for c in schema:
        assert np.array_equal(getattr(back, c["name"]), getattr(rec, c["name"]), equal_nan=True), c["name"]


def test_a_record_pickles_as_the_cores_state_of_the_record_with_its_summary(run):
    _, rec, _ = run
    fn, (state,) = rec.__reduce__()
    assert fn == chaindyn.SimulationRecord._from_state and isinstance(state, bytes) and state[:4] == b"CDST"
    back = fn(state)
    assert back.__reduce__()[1][0] == state
    assert back.summary() == rec.summary()
    with pytest.raises(ValueError, match="^SimulationRecord: cannot unpickle: "):
        fn(state[:-9])


CONTACT_METHODS = {"limit_counts", "summary", "to_dict", "d"}


def contact_names():
    return [c["name"] for c in chaindyn.contact_record_schema()]


def contact_shape(c, lead, sizes, wrist):
    row = tuple(sizes.get(d, d) for d in c["shape"])
    if c["optional"] and not wrist:
        row = tuple(0 for _ in row)
    return tuple(lead) + row


def test_the_contact_schema_is_well_formed():
    schema = chaindyn.contact_record_schema()
    assert [set(c) for c in schema] == [{"name", "shape", "dtype", "unit", "doc", "optional"}] * len(schema)
    assert len(set(contact_names())) == len(schema) == 17
    assert [c["name"] for c in schema if c["optional"]] == ["ee_q", "ee_v"]
    for c in schema:
        assert c["dtype"] in ("float64", "uint8", "bool"), c
        assert all(d in ("n", "nq_e", "nv_e", "d", "6-d") or (isinstance(d, int) and d > 0) for d in c["shape"]), c
        assert c["unit"] and c["doc"] and "\n" not in c["doc"], c


@pytest.mark.parametrize("robot", ["arm", "wrist"])
def test_the_contact_record_holds_exactly_the_schemas_channels_with_their_shapes_and_dtypes(robot):
    if robot == "arm":
        from test_contact_sim import task
        sim = task("plate")
    else:
        from test_pickle import contact_sim
        sim = contact_sim("wrist")
    rec = sim.run(0.01)
    k = len(rec)
    assert k == 11
    # Each size from the first channel that names it; every other channel must agree.
    sizes = {"d": rec.d, "6-d": 6 - rec.d}
    for c in chaindyn.contact_record_schema():
        for axis, d in enumerate(c["shape"], start=1):
            if isinstance(d, str) and not c["optional"]:
                sizes.setdefault(d, getattr(rec, c["name"]).shape[axis])
    assert sizes["n"] == 7 and rec.d == 3
    assert list(rec.to_dict()) == contact_names()
    public = [a for a in dir(chaindyn.ContactRecord) if not a.startswith("_")]
    assert sorted(set(public) - CONTACT_METHODS) == sorted(contact_names())
    for c in chaindyn.contact_record_schema():
        a = getattr(rec, c["name"])
        assert a.shape == contact_shape(c, [k], sizes, robot == "wrist") and a.dtype == np.dtype(c["dtype"]), (c["name"], a.shape)
        assert a is rec.to_dict()[c["name"]] and a is getattr(rec, c["name"]), c["name"]
    assert (rec.ee_q.shape[1] == 7) == (robot == "wrist")
    back = pickle.loads(pickle.dumps(rec))
    assert list(back.to_dict()) == contact_names()
    for c in chaindyn.contact_record_schema():
        a, b = getattr(back, c["name"]), getattr(rec, c["name"])
        assert a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes(), c["name"]
    assert back.summary() == rec.summary()


def stub_attributes(cls: str):
    tree = ast.parse(STUB.read_text(encoding="utf-8"))
    node = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls)
    out = {}
    for a, b in zip(node.body, node.body[1:]):
        if isinstance(a, ast.AnnAssign) and isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant):
            out[a.target.id] = (ast.unparse(a.annotation), b.value.value)
    return out


@pytest.mark.parametrize("cls, schema, sizes", [("SimulationRecord", chaindyn.record_schema, ["dof", "arms"]), ("ContactRecord", chaindyn.contact_record_schema, ["d"])])
def test_the_stub_documents_every_channel_with_its_shape_dtype_and_unit(cls, schema, sizes):
    attrs = stub_attributes(cls)
    assert list(attrs)[:len(sizes)] == sizes
    assert [a for a in attrs if a not in sizes] == [c["name"] for c in schema()], f"{cls}: the stub's channels are not the schema's, in its order"
    kinds = {"float64": "_F64", "uint8": "npt.NDArray[np.uint8]", "int64": "npt.NDArray[np.int64]", "bool": "npt.NDArray[np.bool_]"}
    for c in schema():
        annotation, doc = attrs[c["name"]]
        assert annotation == kinds[c["dtype"]], c["name"]
        assert doc.startswith(shape_text(c) + " "), f"{c['name']}: the stub's doc does not start with {shape_text(c)}"
        units = [u.strip() for u in re.split(r",| or ", c["unit"])]
        if c["unit"] not in ("1", "code", "flags", "joints"):
            assert all(u in doc for u in units), f"{c['name']}: the stub's doc does not give the unit {c['unit']}"
        # The runtime getter carries the stub's doc (the bindings' doc comments are synced).
        assert " ".join(getattr(getattr(chaindyn, cls), c["name"]).__doc__.split()) == " ".join(doc.split()), c["name"]


def docs_table(schema):
    rows = ["| channel | shape | dtype | unit | content |", "| --- | --- | --- | --- | --- |"]
    rows += [f"| `{c['name']}` | {shape_text(c)} | {c['dtype']} | {c['unit']} | {c['doc']} |" for c in schema]
    return "\n".join(rows)


def test_the_docs_tables_of_channels_are_the_schemas():
    text = DOCS.read_text(encoding="utf-8")
    assert docs_table(chaindyn.record_schema()) in text, "docs/python.md: the table of the record's channels differs from chaindyn.record_schema():\n" + docs_table(chaindyn.record_schema())
    assert docs_table(chaindyn.contact_record_schema()) in text, "docs/python.md: the table of the contact record's channels differs from chaindyn.contact_record_schema():\n" + docs_table(chaindyn.contact_record_schema())


def test_the_summary_dicts_have_the_schemas_keys_in_order_with_its_types(run):
    _, rec, _ = run
    s = rec.summary()
    assert list(s) == [f["name"] for f in chaindyn.summary_schema()]
    types = {"int": int, "float": float, "str": str}
    for f in chaindyn.summary_schema():
        v = s[f["name"]]
        base = f["dtype"].removesuffix(" or None")
        assert (v is None and f["dtype"].endswith("or None")) or type(v) is types[base], (f, v)
    text = " ".join(DOCS.read_text(encoding="utf-8").split())
    for fields in (chaindyn.summary_schema(), chaindyn.contact_summary_schema()):
        listed = ", ".join(f"`{f['name']}`" for f in fields)
        assert listed in text, "docs/python.md does not list the summary's keys in order:\n" + listed


def test_a_contact_summary_has_the_contact_schemas_keys():
    from test_contact_sim import task

    s = task(env_kind="fixed").run(0.01).summary()
    assert list(s) == [f["name"] for f in chaindyn.contact_summary_schema()]
