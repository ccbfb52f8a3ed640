"""``bergman``: Bergman's minimal glucose–insulin model of a diabetic patient, with a meal
(docs/method.md). Time in minutes.

    G' = −p1·(G − Gb) − X·G + w·M      plasma glucose (mg/dL)
    X' = −p2·X + p3·(I − Ib)           remote insulin action (1/min)
    I' = −n·(I − Ib) + u/VI            plasma insulin (µU/mL); u the infusion (µU/min)
    M' = −M/meal_tau                   glucose appearance from a meal (mg/dL/min)

y = G, relative order 3 in u. A meal is ``initial.M``; ``model.w: 0`` is a model that knows
nothing of meals, an error of model form.
"""

from __future__ import annotations

from fpijax._plant import Param, Plant


def vector_field(s, u, p):
    """The model's equations (module docstring).

    **Arguments:**

    - `s`: the state (G, X, I, M) (mg/dL, 1/min, µU/mL, mg/dL/min).
    - `u`: the insulin infusion (µU/min).
    - `p`: the parameters (``bergman``'s keys).

    **Returns:**

    (G', X', I', M'), per minute.
    """
    G, X, I, M = s
    return (
        -p.p1 * (G - p.Gb) - X * G + p.w * M,
        -p.p2 * X + p.p3 * (I - p.Ib),
        -p.n * (I - p.Ib) + u / p.VI,
        -M / p.meal_tau,
    )


def initial_state(nominal, p):
    """The initial state: the patient at the nominal glucose, basal insulin, no meal.

    **Arguments:**

    - `nominal`: (y_N, y_N', …) at t = 0 (mg/dL, mg/dL/min, …).
    - `p`: the exact plant's parameters.

    **Returns:**

    (G, X, I, M) = (y_N(0), 0, Ib, 0); a meal is ``initial.M``.
    """
    zero = 0.0 * nominal[0]
    return (nominal[0], zero, zero + p.Ib, zero)


PLANT = Plant(
    name="bergman",
    doc="Bergman minimal glucose-insulin model of a diabetic patient, with a meal",
    states=("G", "X", "I", "M"),
    outputs=("G",),
    order=3,
    params={
        "p1": Param(0.028735, "1/min", 0.0, 10.0, "glucose effectiveness"),
        "p2": Param(0.028344, "1/min", 0.0, 10.0, "decay of remote insulin action",
                    positive=True),
        "p3": Param(5.035e-5, "1/min^2 per uU/mL", 0.0, 1.0, "insulin sensitivity gain",
                    positive=True),
        "n": Param(0.0926, "1/min", 0.0, 10.0, "insulin clearance"),
        "VI": Param(12000.0, "mL", 0.0, 1e7, "insulin distribution volume", positive=True),
        "Gb": Param(140.0, "mg/dL", 0.0, 2000.0, "basal glucose"),
        "Ib": Param(15.0, "uU/mL", 0.0, 2000.0, "basal insulin"),
        "w": Param(1.0, "", 0.0, 100.0, "weight of the meal's glucose appearance"),
        "meal_tau": Param(20.0, "min", 0.0, 1e4, "meal absorption time", positive=True),
    },
    vector_field=vector_field,
    output=lambda s, p: s[0],
    initial_state=initial_state,
    units={"G": "mg/dL", "X": "1/min", "I": "uU/mL", "M": "mg/dL/min", "y": "mg/dL",
           "u": "uU/min", "t": "min"},
    defaults={
        "nominal": {"kind": "approach", "start": 140.0, "target": 100.0, "tau": 30.0},
        "controller": {"Lambda": 0.05, "D": 1.0, "D_q": 1.0e7},
        "simulation": {"t_end": 600.0, "dt": 1.0, "substeps": 4, "error_limit": 200.0},
    },
)
