"""The standard FMUs and systems as data: the catalog (fmus/catalog.py) and the scenario's
systems (atvsim/scenario.py SYSTEMS); the cache trusts only complete archives."""

from __future__ import annotations

import zipfile

import pytest

from atvsim import scenario as sc
from fmus.catalog import FMI_VERSIONS, REGISTRY, ROOT, is_complete, standard_fmu


def test_every_standard_fmu_has_the_build_modules_protocol():
    for name, entry in REGISTRY.items():
        module = entry.load()
        assert callable(module.build) and callable(module.parameter_problems), name
        assert {entry.identifier(v) for v in FMI_VERSIONS} <= {
            module.MODEL_IDENTIFIER,
            getattr(module, "MODEL_IDENTIFIER_3", module.MODEL_IDENTIFIER),
        }
        assert module.parameter_problems({"no_such_parameter": 1.0}, None), name  # refused, by name
    assert REGISTRY["plant"].identifier("3.0") == "atvsim_plant3"  # a second pythonfmu script


def test_every_source_in_an_fmus_folder_is_in_its_cache_key():
    """A C file or build script added to an FMU's folder changes its cache key, or a stale
    FMU would be served from the cache."""
    for name, entry in REGISTRY.items():
        keyed = set(entry.files())
        folder = ROOT / "fmus" / name
        sources = [p for p in folder.rglob("*") if p.suffix in (".c", ".h") or p.name == "build.py"]
        missing = [str(p.relative_to(ROOT)) for p in sources if p not in keyed]
        assert not missing, f"{name}: {missing} are not in its cache key"
        assert all(p.is_file() for p in keyed) and keyed, name


def test_every_standard_system_names_registered_fmus_and_their_variables():
    for system_name, system in sc.SYSTEMS.items():
        assert system.components[0] == "plant", system_name
        assert set(system.components) <= set(REGISTRY), system_name
        for a, b, _ in system.connections:
            assert a.split(".")[0] in system.components and b.split(".")[0] in system.components, (a, b)
    assert set(sc.DEVICES) == set(REGISTRY) - {"plant"}


@pytest.mark.compiler
@pytest.mark.exudyn
def test_a_new_standard_system_is_one_entry(monkeypatch):
    """A speed limiter without the indicator (its ground class left at its start, the
    highest grip): one entry, and scenarios name it, take its sections and route the
    rider's inputs to it, with no other change."""
    limiter = sc.StandardSystem(
        ("plant", "sensors", "estimator", "controller"),
        (
            *sc.SENSOR_CONNECTIONS,
            *sc.ESTIMATOR_CONNECTIONS,
            *(c for c in sc.CONTROLLER_CONNECTIONS if not c[0].startswith("wsm.")),
        ),
        sc.CLOSED_LOOP_INPUTS,
    )
    monkeypatch.setitem(sc.SYSTEMS, "plant+limiter", limiter)
    doc = {
        "system": "plant+limiter",
        "stop": 1.0,
        "controller": {"parameters": {"llt_limit": 0.6}},
        "inputs": {"speed": 5.0, "steering": 0.05},
        "__source__": "limiter.toml",
    }
    scenario = sc.parse_scenario(doc)
    spec = sc.scenario_system(scenario)
    assert [c.name for c in spec.components] == ["plant", "sensors", "estimator", "controller"]
    assert spec.components[3].parameters["llt_limit"] == 0.6
    assert {i.target for i in spec.inputs} >= {"controller.v_rider", "controller.delta_rider"}
    assert set(sc.model_identity(scenario)) == {"plant", "sensors", "estimator", "controller", "learnt"}
    bad = {**doc, "controller": {"parameters": {"llt_limit": 2.0}}}
    with pytest.raises(sc.InvalidSystemError, match=r"controller\.parameters\.llt_limit"):
        sc.parse_scenario(bad)


@pytest.mark.compiler
def test_a_cached_fmu_without_binaries_is_rebuilt(tmp_path, monkeypatch):
    monkeypatch.setenv("ATVSIM_FMU_CACHE", str(tmp_path))
    fmu = standard_fmu("controller")
    assert is_complete(fmu)
    with zipfile.ZipFile(fmu) as z:
        description = z.read("modelDescription.xml")
    with zipfile.ZipFile(fmu, "w") as z:  # what was once found in a cache: no binaries/
        z.writestr("modelDescription.xml", description)
    assert not is_complete(fmu)
    assert standard_fmu("controller") == fmu and is_complete(fmu)
    fmu.write_bytes(b"not a zip")
    assert not is_complete(fmu)
    assert standard_fmu("controller") == fmu and is_complete(fmu)
