"""The record and summary schemas (``chaindyn.record_schema()``, ``summary_schema()``,
``contact_summary_schema()``, the core's ``Record::CHANNELS`` and ``FIELDS``), and everything
derived from them or checked against them: a channel the schema lists is an attribute of
``SimulationRecord`` with the schema's shape and dtype, a key of ``to_dict()``, of
``run_batch``'s stacked dict and of an unpickled record, an attribute of the stub whose doc
gives its shape and unit, and a row of docs/python.md's table; nothing else is. The summary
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


def shape_of(c, lead, n):
    return tuple(lead) + tuple(n if d == "N12" else d for d in c["shape"])


def shape_text(c):
    dims = ["K"] + [str(d) for d in c["shape"]]
    return "(K,)" if len(dims) == 1 else "(" + ", ".join(dims) + ")"


def names():
    return [c["name"] for c in chaindyn.record_schema()]


def test_the_schema_is_well_formed():
    schema = chaindyn.record_schema()
    assert [set(c) for c in schema] == [{"name", "shape", "dtype", "unit", "doc"}] * len(schema)
    assert len(set(names())) == len(schema) == 22
    for c in schema:
        assert c["dtype"] in ("float64", "uint8", "int64")
        assert all(d == "N12" or (isinstance(d, int) and d > 0) for d in c["shape"]), c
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
    methods = {"limit_counts", "summary", "to_dict", "dof"}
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


def test_an_unpickled_record_with_a_channel_of_the_wrong_shape_is_refused(run):
    _, rec, _ = run
    fn, (state,) = rec.__reduce__()
    c = chaindyn.record_schema()[-1]
    state["channels"][c["name"]] = np.zeros((len(rec), 3))
    with pytest.raises(ValueError, match=c["name"]):
        fn(state)


def stub_attributes(cls: str):
    tree = ast.parse(STUB.read_text(encoding="utf-8"))
    node = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls)
    out = {}
    for a, b in zip(node.body, node.body[1:]):
        if isinstance(a, ast.AnnAssign) and isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant):
            out[a.target.id] = (ast.unparse(a.annotation), b.value.value)
    return out


def test_the_stub_documents_every_channel_with_its_shape_dtype_and_unit():
    attrs = stub_attributes("SimulationRecord")
    assert [a for a in attrs if a != "dof"] == names()
    kinds = {"float64": "_F64", "uint8": "npt.NDArray[np.uint8]", "int64": "npt.NDArray[np.int64]"}
    for c in chaindyn.record_schema():
        annotation, doc = attrs[c["name"]]
        assert annotation == kinds[c["dtype"]], c["name"]
        assert doc.startswith(shape_text(c) + " "), f"{c['name']}: the stub's doc does not start with {shape_text(c)}"
        units = [u.strip() for u in re.split(r",| or ", c["unit"])]
        if c["unit"] not in ("1", "code", "flags", "joints"):
            assert all(u in doc for u in units), f"{c['name']}: the stub's doc does not give the unit {c['unit']}"


def docs_table(schema):
    rows = ["| channel | shape | dtype | unit | content |", "| --- | --- | --- | --- | --- |"]
    rows += [f"| `{c['name']}` | {shape_text(c)} | {c['dtype']} | {c['unit']} | {c['doc']} |" for c in schema]
    return "\n".join(rows)


def test_the_docs_table_of_channels_is_the_schema():
    text = DOCS.read_text(encoding="utf-8")
    assert docs_table(chaindyn.record_schema()) in text, "docs/python.md: the table of the record's channels differs from chaindyn.record_schema():\n" + docs_table(chaindyn.record_schema())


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
