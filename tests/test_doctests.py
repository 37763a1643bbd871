"""The runnable examples in the docstrings: every module's doctests pass, and the main
entry points have one."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

PACKAGES = ["hinfblocks.synthesis", "hinfblocks.blocks", "hinfblocks.diagrams"]

#: The main entry points, each of which must carry at least one example.
ENTRY_POINTS = [
    "hinfblocks.synthesis.sof.refine.refined_synthesis",
    "hinfblocks.synthesis.hinf.projected.hinf_lmi_synthesis",
    "hinfblocks.synthesis.lpv.synthesis.lft_synthesis",
    "hinfblocks.synthesis.lmi.gkyp.certify",
    "hinfblocks.synthesis.systems.norms.peak_gain",
    "hinfblocks.synthesis.results.jsonable",
    "hinfblocks.blocks.controllers.StaticOutputFeedback",
    "hinfblocks.diagrams.sea_loop.make_sea_loop",
    "hinfblocks.diagrams.symbolic.multibody_model",
    "hinfblocks.synthesis.lpv.quasi_lpv.quasi_lpv_factorization",
    "hinfblocks.synthesis.lpv.tracking.tracking_plant",
    "hinfblocks.synthesis.models.arm.tracking.arm_tracking_plant",
]


def _modules():
    names = []
    for package_name in PACKAGES:
        package = importlib.import_module(package_name)
        names.append(package_name)
        for info in pkgutil.walk_packages(package.__path__, prefix=package_name + "."):
            names.append(info.name)
    return names


@pytest.mark.parametrize("module_name", _modules())
def test_module_doctests_pass(module_name):
    module = importlib.import_module(module_name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for test in finder.find(module, module_name):
        if test.lineno is None or test.filename is None:
            continue
        if test.filename != getattr(module, "__file__", test.filename):
            continue  # a re-export: tested in its own module
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} doctest example(s) failed in {module_name}"


@pytest.mark.parametrize("dotted", ENTRY_POINTS)
def test_main_entry_points_carry_an_example(dotted):
    module_name, name = dotted.rsplit(".", 1)
    obj = getattr(importlib.import_module(module_name), name)
    tests = doctest.DocTestFinder(recurse=False).find(obj, dotted)
    assert any(t.examples for t in tests), f"{dotted} has no runnable example"
