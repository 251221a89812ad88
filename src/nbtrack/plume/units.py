"""Concentration units to kg m-3: mass concentrations in any common spelling, mixing ratios by volume.

Mass concentrations: ``kg``, ``g``, ``mg``, ``ug`` (``µg``, ``μg``, ``mcg``, ``microgram``),
``ng``, ``pg`` per cubic metre, written ``ug m-3``, ``ug/m3``, ``µg/m³``, ``ug/m**3``,
``ug m^-3``, ``ug.m-3``, ``MICROGRAMS/M**3`` (AERMOD), ``micrograms per cubic meter`` ...

Mixing ratios by volume (``ppm``/``ppmv``, ``ppb``/``ppbv``, ``ppt``/``pptv``, ``mol/mol``,
``umol/mol``, ``nmol/mol``, ``pmol/mol``) need the gas's molar mass M (g/mol); with the
ideal gas law at temperature T (K, default 298.15 = 25 °C) and pressure p (Pa, default
101325 = 1 atm):  c [kg m-3] = x [mol/mol] · M [g/mol] · 1e-3 · p / (R T).
"""

from __future__ import annotations

import re

import numpy as np

from ..errors import InputError

#: Molar gas constant, J mol-1 K-1 (CODATA 2018, exact).
R = 8.314462618
T_DEFAULT = 298.15
P_DEFAULT = 101325.0

_MASS = {"kg": 1.0, "g": 1e-3, "mg": 1e-6, "ug": 1e-9, "mcg": 1e-9, "ng": 1e-12, "pg": 1e-15}
_WORDS = (("kilograms", "kg"), ("kilogram", "kg"), ("milligrams", "mg"), ("milligram", "mg"),
          ("micrograms", "ug"), ("microgram", "ug"), ("nanograms", "ng"), ("nanogram", "ng"),
          ("picograms", "pg"), ("picogram", "pg"), ("grams", "g"), ("gram", "g"),
          ("percubicmetres", "/m3"), ("percubicmetre", "/m3"), ("percubicmeters", "/m3"),
          ("percubicmeter", "/m3"), ("cubicmetres", "m3"), ("cubicmeters", "m3"),
          ("metres", "m"), ("meters", "m"), ("metre", "m"), ("meter", "m"))
_MASS_RE = re.compile(r"^(kg|g|mg|ug|mcg|ng|pg)(?:/m3|m-3)$")
_RATIO = {"ppm": 1e-6, "ppmv": 1e-6, "ppb": 1e-9, "ppbv": 1e-9, "ppt": 1e-12, "pptv": 1e-12,
          "mol/mol": 1.0, "molmol-1": 1.0, "umol/mol": 1e-6, "umolmol-1": 1e-6,
          "nmol/mol": 1e-9, "nmolmol-1": 1e-9, "pmol/mol": 1e-12, "pmolmol-1": 1e-12}
#: Dimensionless ratios that do not say "by volume": refused.
_AMBIGUOUS_RE = re.compile(r"^(1e-\d+|1|%|percent|kg/kg|kgkg-1|g/kg|gkg-1|ppmm|ppbm)$")
ACCEPTED = ("kg m-3, g m-3, mg m-3, ug m-3 (µg/m³), ng m-3 or pg m-3, or a mixing ratio by "
            "volume (ppm, ppb, ppt, mol/mol) with the molar mass")


def normalise(units) -> str:
    """``units`` lower-cased with µ -> u, words -> symbols, and spaces, ``*``, ``^``, ``.`` removed."""
    text = str(units).strip().lower()
    text = text.replace("µ", "u").replace("μ", "u").replace("⁻³", "-3").replace("³", "3")
    text = re.sub(r"[\s*^.·_]+", "", text)
    for word, symbol in _WORDS:
        text = text.replace(word, symbol)
    return text


def conversion(units, source: str | None = None, *, molar_mass: float | None = None,
               temperature: float | None = None, pressure: float | None = None) -> tuple[float, str | None]:
    """Factor from ``units`` to kg m-3, and a note saying what was converted (None for kg m-3).

    Raises InputError for missing or unknown units, for a mixing ratio without
    ``molar_mass`` (g/mol), and for implausible molar mass, temperature (K) or pressure (Pa).
    """
    if units is None or not str(units).strip():
        raise InputError("units", units, f"a units attribute (or units=...): {ACCEPTED}", source)
    key = normalise(units)
    m = _MASS_RE.match(key)
    if m:
        factor = _MASS[m.group(1)]
        return factor, (None if factor == 1.0 else f"units {units!r} converted to kg m-3 (x {factor:g})")
    if key in _RATIO:
        if molar_mass is None:
            raise InputError(
                "units", units,
                f"a mass concentration ({ACCEPTED}); a mixing ratio such as ppm needs the gas's "
                "molar mass M to convert: give molar_mass=M in g/mol (nbtrack plume --molar-mass M; "
                "25 °C and 1 atm unless --temperature K / --pressure Pa): "
                "c[kg m-3] = ppm * 1e-6 * M[kg/mol] * p / (R T)", source)
        t = T_DEFAULT if temperature is None else _positive("temperature", temperature, 150.0, 400.0,
                                                            "K (25 °C = 298.15 K)", source)
        p = P_DEFAULT if pressure is None else _positive("pressure", pressure, 1e3, 2e5,
                                                         "Pa (1 atm = 101325 Pa)", source)
        mm = _positive("molar_mass", molar_mass, 1.0, 1000.0, "g/mol", source)
        factor = _RATIO[key] * mm * 1e-3 * p / (R * t)
        return factor, (f"units {units!r} (by volume) converted to kg m-3 with molar mass {mm:g} g/mol "
                        f"at {t:g} K and {p:g} Pa (x {factor:.6g})")
    if _AMBIGUOUS_RE.match(key):
        raise InputError("units", units, f"{ACCEPTED}; {units!r} does not say whether it is by "
                         "volume or by mass: give units='ppmv' (or the mass concentration)", source)
    raise InputError("units", units, f"a mass concentration: {ACCEPTED}", source)


def is_concentration(units) -> bool:
    """True if ``units`` is a mass concentration or a mixing ratio by volume we can convert."""
    if units is None or not str(units).strip():
        return False
    key = normalise(units)
    return bool(_MASS_RE.match(key)) or key in _RATIO


def _positive(name: str, value, lo: float, hi: float, unit: str, source: str | None) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(name, value, f"a number in {unit}", source) from None
    if not (np.isfinite(v) and lo <= v <= hi):
        raise InputError(name, value, f"a value in {lo:g} .. {hi:g} {unit}", source)
    return v


def convert_noted(values, file_units, src, notes, *, units=None, molar_mass=None, temperature=None,
             pressure=None) -> np.ndarray:
    """``values`` in kg m-3; the conversion (and a units= override) noted."""
    given = file_units if units is None else units
    if units is not None and file_units is not None and str(file_units).strip() != str(units).strip():
        notes.append(f"units {units!r} as given (the file says {file_units!r})")
    elif units is not None and file_units is None:
        notes.append(f"units {units!r} as given")
    factor, note = conversion(given, src, molar_mass=molar_mass, temperature=temperature,
                                     pressure=pressure)
    if note:
        notes.append(note)
    return values * factor
