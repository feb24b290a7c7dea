"""The FPI controller's fuzzy system (paper section 4.2, Eqs. 16-21, Fig. 7, Table II).

Three modules, one public surface (the names below):

- :mod:`pedestal_core.fuzzy.system`: the system as data (:class:`FuzzySystem`), the paper's
  defaults (Table II, even sets), evaluation from Python, JSON and MATLAB ``.fis`` I/O.
- :mod:`pedestal_core.fuzzy.coding`: systems from parameters, the feature coding of
  Eqs. 18-21 and the full coding (every vertex, width and rule a variable).
- :mod:`pedestal_core.fuzzy.kernels`: the compiled Mamdani inference over one packed array
  (exact centroid, sampled centroid, lookup table), :func:`fis_eval` being its entry point
  for the compiled simulator and the controllers.
"""

from pedestal_core.fuzzy.coding import (
    SIGMA_BOUNDS,
    WIDTH_BOUNDS,
    feature_rules,
    feature_system,
    feature_vertices,
    full_bounds,
    full_integrality,
    full_size,
    full_system,
    full_vector,
    gaussian_sets_at,
    triangle_sets_at,
)
from pedestal_core.fuzzy.kernels import fis_eval
from pedestal_core.fuzzy.system import (
    DEFAULT_LUT_SIZE,
    DEFAULT_SAMPLES,
    INPUT_NAMES,
    METHODS,
    OUTPUT_NAMES,
    SET_NAMES_7,
    TABLE_II_DKI,
    TABLE_II_DKP,
    TABLE_II_RULES,
    FuzzyError,
    FuzzySystem,
    even_input_sets,
    even_output_sets,
    set_names,
    system_from_dict,
    system_from_fis,
    system_to_dict,
    system_to_fis,
    table_ii_system,
)

__all__ = [
    "DEFAULT_LUT_SIZE",
    "DEFAULT_SAMPLES",
    "INPUT_NAMES",
    "METHODS",
    "OUTPUT_NAMES",
    "SET_NAMES_7",
    "SIGMA_BOUNDS",
    "TABLE_II_DKI",
    "TABLE_II_DKP",
    "TABLE_II_RULES",
    "WIDTH_BOUNDS",
    "FuzzyError",
    "FuzzySystem",
    "even_input_sets",
    "even_output_sets",
    "feature_rules",
    "feature_system",
    "feature_vertices",
    "fis_eval",
    "full_bounds",
    "full_integrality",
    "full_size",
    "full_system",
    "full_vector",
    "gaussian_sets_at",
    "set_names",
    "system_from_dict",
    "system_from_fis",
    "system_to_dict",
    "system_to_fis",
    "table_ii_system",
    "triangle_sets_at",
]
