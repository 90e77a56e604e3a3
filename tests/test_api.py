"""The curated top-level API: one obvious name for each job, loaded when first used."""

from __future__ import annotations

import subprocess
import sys

import ssme_detect


def test_every_public_name_resolves_to_the_object_of_its_home_module() -> None:
    import importlib

    for name in ssme_detect.__all__:
        obj = getattr(ssme_detect, name)
        home = ssme_detect._LAZY.get(name)
        if home is not None:
            assert obj is getattr(importlib.import_module(home), name)
    assert sorted(dir(ssme_detect)) == sorted(ssme_detect.__all__)


def test_importing_the_package_loads_neither_torch_nor_dask() -> None:
    code = "import sys, ssme_detect; print('torch' in sys.modules, 'distributed' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_an_unknown_name_is_an_attribute_error() -> None:
    import pytest

    with pytest.raises(AttributeError, match="has no attribute 'fit_alphas'"):
        ssme_detect.fit_alphas  # noqa: B018
