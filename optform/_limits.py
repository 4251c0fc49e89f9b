"""Documented limits of optform that the light command-line parser shows in ``--help``.

Standard library only: building the parser must not import numpy (see
``optform.cli._args``). Each limit is defined here once and imported where it is enforced.
"""

#: Cases a design may have before :func:`optform.sweep.run` refuses it (override with
#: ``max_cases=`` / ``--max-cases``). A million cases of the usual 5-50 ms are 1.5-15 h
#: on two cores and about 1 GB of database; a typo in a grid (``num = 1000`` for 10)
#: gives far more.
DEFAULT_MAX_CASES = 1_000_000

#: Seconds a case may run before it is killed and stored as failed (``case_timeout=``,
#: ``--case-timeout``, ``[sweep] case_timeout``; ``inf`` for no limit). Ten minutes is
#: about 10^4 times a case of the paper's studies, and short enough that a case that
#: never ends costs one coffee, not a night. Enforced where cases run in child
#: processes (every executor but the in-process serial one, see
#: :class:`optform.sweep.Serial`).
DEFAULT_CASE_TIMEOUT = 600.0

# ---------------------------------------------------------------- inputs (issue 23)
#: Bytes an input file may have (scenario, design and topology files: TOML, JSON, CSV,
#: the data of an ``.npy``; the JSON of a saved result): larger files are refused with
#: :class:`~optform.errors.SizeLimitError` before they are read (override
#: ``allow_large=True`` / ``--allow-large``). 16 MiB is a dense CSV adjacency of about
#: 2900 vehicles, an ``.npy`` one of 1400 (float64), a JSON edge list of a million
#: edges, and several seconds of Python's TOML parser; larger graphs are given as
#: generators (``name = "ring"``, ``n = ...``) or through the Python API.
INPUT_BYTES_LIMIT = 16 * 2**20

#: Levels of nesting (arrays and tables, ``[`` and ``{``) a TOML or JSON input may have:
#: deeper documents are refused with the line and column of the first bracket too deep,
#: before the parser recurses. optform's own files nest at most 8 levels.
NESTING_LIMIT = 64

#: Digits an integer literal of a TOML or JSON input may have (int64 has 19): a longer
#: integer is refused with its line and column before it is converted (Python refuses
#: to convert more than 4300 digits, and no count or seed of optform needs more than 19).
INTEGER_DIGITS_LIMIT = 19

#: Vehicles a topology may have: a larger ``n`` (in a file, on the command line or in a
#: call) is refused before any array of that size is allocated (override
#: ``allow_large=True`` / ``--allow-large``). A ring of 10^6 vehicles is built in about
#: 0.4 s and 0.3 GB.
VEHICLE_LIMIT = 1_000_000

#: Bytes a run, an analysis or a topology may allocate by its estimate before it starts
#: (``optform.sim._guards.MEMORY_LIMIT`` and the topology generators; override
#: ``allow_large=True`` / ``--allow-large``).
MEMORY_LIMIT = 4 * 1024 ** 3

#: Bytes per stored entry of a sparse adjacency while a topology is built (edge list,
#: both directions, sort keys, the CSR arrays; measured with tracemalloc: 136 for a ring,
#: 126 for a random geometric graph), and per vehicle (indptr, degrees).
TOPOLOGY_BYTES_PER_ENTRY = 150
TOPOLOGY_BYTES_PER_VEHICLE = 24

#: How every size limit is lifted, quoted by every SizeLimitError.
ALLOW_LARGE_HINT = "pass allow_large=True (command line: --allow-large) to run it anyway"


def human_bytes(b: float) -> str:
    """``2147483648 -> '2 GiB'``."""
    for unit, size in (("TiB", 1024 ** 4), ("GiB", 1024 ** 3), ("MiB", 1024 ** 2),
                       ("KiB", 1024)):
        if b >= size:
            return f"{b / size:.3g} {unit}"
    return f"{int(b)} B"
