"""A library of interaction primitives: several named BIP models in one file.

Each primitive (``handshake``, ``fist_bump``, ...) is a :class:`~bip_ros.core.model.BipModel`
trained on its own labelled demonstrations, with its own prior and its own tuned noise. All
primitives share the DoFs (names, units, observed indices), so one observation feeds every
primitive's filter (:mod:`bip_ros.core.recognition`).

File format: one ``.npz`` archive, loaded with ``allow_pickle=False``. Its ``header`` array is
JSON ``{"format": "bip_ros.library", "format_version": 1, "primitives": [{"name": ...,
"header": <the BipModel header>}, ...]}``; primitive ``i``'s arrays are stored as
``p<i>.<array>`` (``p0.offset``, ``p0.cov_w``, ...). A single-model file (``bip_ros.model``,
any readable version) loads as a library of one, named by its ``info['interaction']`` or
:data:`DEFAULT_NAME`.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from .model import FORMAT_NAME as MODEL_FORMAT
from .model import BipModel, ModelError, read_npz, write_npz

__all__ = ['LIBRARY_FORMAT', 'LIBRARY_VERSION', 'DEFAULT_NAME', 'PrimitiveLibrary',
           'load_library']

LIBRARY_FORMAT = 'bip_ros.library'
LIBRARY_VERSION = 1
DEFAULT_NAME = 'handshake'
_NAME = re.compile(r'^[A-Za-z][A-Za-z0-9_]{0,63}$')


@dataclass
class PrimitiveLibrary:
    """Named primitives (``names[i]`` is ``models[i]``), in a fixed order."""

    names: list[str]
    models: list[BipModel]

    def __post_init__(self) -> None:
        self.validate()

    def __len__(self) -> int:
        return len(self.models)

    def __getitem__(self, name: str) -> BipModel:
        return self.models[self.index(name)]

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f'no primitive {name!r} (have {", ".join(self.names)})') from None

    @property
    def first(self) -> BipModel:
        return self.models[0]

    def validate(self) -> None:
        """Names valid and unique, at least one primitive, every primitive on the same DoFs
        and observed indices; a :class:`ModelError` otherwise."""
        if not self.models or len(self.names) != len(self.models):
            raise ModelError('a library needs one name per primitive and at least one')
        for n in self.names:
            if not isinstance(n, str) or not _NAME.match(n):
                raise ModelError(f'bad primitive name {n!r} (a letter, then letters, digits, _)')
        if len(set(self.names)) != len(self.names):
            raise ModelError(f'primitive names repeat: {self.names}')
        ref = self.models[0]
        for name, m in zip(self.names[1:], self.models[1:]):
            if (m.dof_names != ref.dof_names or m.units != ref.units
                    or not np.array_equal(m.observed_idx, ref.observed_idx)):
                raise ModelError(f'primitive {name!r} has other DoFs than {self.names[0]!r}')

    @classmethod
    def of(cls, models: dict[str, BipModel]) -> 'PrimitiveLibrary':
        return cls(list(models), list(models.values()))

    # ------------------------------------------------------------------ file
    def save(self, path: str | Path) -> Path:
        """Write the library to exactly ``path``. A library of one is still a library file."""
        header = {'format': LIBRARY_FORMAT, 'format_version': LIBRARY_VERSION,
                  'primitives': [{'name': n, 'header': m.header()}
                                 for n, m in zip(self.names, self.models)]}
        arrays = {f'p{i}.{k}': v for i, m in enumerate(self.models)
                  for k, v in m.arrays().items()}
        return write_npz(path, header, arrays)

    @classmethod
    def load(cls, path: str | Path) -> 'PrimitiveLibrary':
        """A library file, or a single-model file as a library of one; any problem is a
        one-line :class:`ModelError`."""
        path = Path(path)
        header, arrays = read_npz(path)
        fmt = header.get('format') if isinstance(header, dict) else None
        if fmt == MODEL_FORMAT:
            model = BipModel.load(path)
            return cls([str(model.info.get('interaction', DEFAULT_NAME))], [model])
        if fmt != LIBRARY_FORMAT:
            raise ModelError(f'{path}: not a bip_ros model or library file (format {fmt!r})')
        if header.get('format_version') != LIBRARY_VERSION:
            raise ModelError(f'{path}: library format version {header.get("format_version")!r},'
                             f' this bip_ros reads version {LIBRARY_VERSION}')
        prims = header.get('primitives')
        if not isinstance(prims, list) or not prims:
            raise ModelError(f'{path}: library has no primitives')
        names, models = [], []
        for i, prim in enumerate(prims):
            if not isinstance(prim, dict) or not isinstance(prim.get('header'), dict):
                raise ModelError(f'{path}: primitive {i} has no header')
            sub = {k.split('.', 1)[1]: v for k, v in arrays.items() if k.startswith(f'p{i}.')}
            names.append(prim.get('name'))
            models.append(BipModel.from_parts(prim['header'], sub, f'{path} primitive {i}'))
        return cls(names, models)


def load_library(path: str | Path, names: Sequence[str] | None = None) -> PrimitiveLibrary:
    """:meth:`PrimitiveLibrary.load`, restricted to ``names`` (in that order) when given."""
    lib = PrimitiveLibrary.load(path)
    if names is None:
        return lib
    try:
        return PrimitiveLibrary(list(names), [lib[n] for n in names])
    except KeyError as exc:
        raise ModelError(f'{path}: {exc.args[0]}') from None
