"""What a settings dataclass says about its fields: descriptions, defaults, types.

The settings dataclasses (:class:`recalage.cre.CRESettings`, :class:`recalage.updating.UpdateSettings`)
are the one home of every setting: their numpydoc ``Attributes`` sections are the documentation,
their defaults the defaults, their ``__post_init__`` the validation. The study file's
``[settings]`` table and the command line's help are derived from them with these functions.

Examples
--------
>>> from recalage.cre import CRESettings
>>> attribute_docs(CRESettings)["gamma"]
'Split between the strain and kinetic parts of the CRE, 0 < gamma < 1.'
>>> setting_help(CRESettings, "gamma")
'Split between the strain and kinetic parts of the CRE, 0 < gamma < 1 (default 0.5)'
>>> field_kinds(CRESettings)["noise_level"]
(<class 'float'>, <class 'int'>)
"""

from __future__ import annotations

import dataclasses
import re

#: TOML value types accepted for a field of each annotated type
_KINDS = {"float": (float, int), "int": int, "bool": bool, "str": str, "tuple": list}


def attribute_docs(cls) -> dict[str, str]:
    """The first sentence of each entry of the ``Attributes`` section of ``cls``'s docstring.

    An entry ``a, b : type`` documents both names.
    """
    doc = cls.__doc__ or ""
    m = re.search(r"^\s*Attributes\n\s*-+\n(.*?)(?:\n\s*\n\s*[A-Z][a-z]+\n\s*-+\n|\Z)", doc, re.S | re.M)
    if not m:
        return {}
    out: dict[str, str] = {}
    lines = m.group(1).splitlines()
    indent = min(len(x) - len(x.lstrip()) for x in lines if x.strip())
    names: list[str] = []
    text: list[str] = []

    def flush():
        if names:
            body = " ".join(text).strip()
            first = re.split(r"(?<=\.)\s+(?=[A-Z(`])", body, maxsplit=1)[0] if body else ""
            for n in names:
                out[n] = first
    for line in lines:
        if line.strip() and len(line) - len(line.lstrip()) == indent:
            flush()
            names = [n.strip() for n in line.split(":", 1)[0].split(",")]
            text = []
        elif line.strip():
            text.append(line.strip())
    flush()
    return out


def setting_help(cls, name: str) -> str:
    """Command-line help of a setting: its description and its default."""
    default = {f.name: f.default for f in dataclasses.fields(cls)}[name]
    desc = attribute_docs(cls).get(name, name).rstrip(".")
    return f"{desc} (default {default})" if default is not None and default != () else desc


def field_kinds(cls) -> dict[str, type | tuple]:
    """The TOML value types accepted for each field, from the field annotations."""
    out = {}
    for f in dataclasses.fields(cls):
        kinds: list = []
        for t in str(f.type).split("|"):
            t = t.strip()
            if t == "None":
                continue
            k = _KINDS.get(t, object)
            kinds += list(k) if isinstance(k, tuple) else [k]
        kinds = list(dict.fromkeys(kinds))
        out[f.name] = kinds[0] if len(kinds) == 1 else tuple(kinds)
    return out
