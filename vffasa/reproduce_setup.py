"""What ``vffasa reproduce`` runs and how its report names it.

Table II's two readings of the front-link inertia, the controllers, allocators and noise levels
of the grid, the report's row labels, and the paper's numbers (section V, :mod:`vffasa.paper`)
beside which ours are shown. :mod:`vffasa.reproduce` runs the grid, :mod:`vffasa.reproduce_report`
writes the report.
"""

from __future__ import annotations

from vffasa.paper import ALLOCATOR_CONE_MARGIN, CONTROLLER_PARAMS, FAULT_RESULTS, RESULTS

__all__ = [
    "ALLOCATORS",
    "CONTROLLERS",
    "FULL_M",
    "LABELS",
    "NOISES",
    "OBSERVER",
    "PAPER",
    "PAPER_CONE_MARGIN",
    "PAPER_CONTROLLER_PARAMS",
    "PAPER_FAULT",
    "PAPER_PUSH",
    "READINGS",
    "READING_TEXT",
    "REPORT_ROWS",
    "TABLE2_CHOICES",
]

#: The readings of Table II's front-link I_zz: name → built-in robot (:mod:`vffasa.robots`).
READINGS = {"corrected": "crocodile", "published": "crocodile-published"}
#: What ``table2`` may be: one reading, or both side by side.
TABLE2_CHOICES = ("both", "corrected", "published")
READING_TEXT = {
    "corrected": "corrected (b_f1 I_zz = 128.845e-3 kg m², Table II's 1288.45e-3 read as a ×10"
    " misprint; `urdf/crocodile_torso.urdf`)",
    "published": "published (b_f1 I_zz = 1288.45e-3 kg m² as printed, no rigid body has it;"
    " `urdf/crocodile_torso_published.urdf`)",
}

#: VF-MPC is ours with a Riccati terminal cost; "vf-mpc-paper" the paper's statement of it.
CONTROLLERS = ("vf-fasa", "mf-pd", "dc-pd", "vf-mpc", "vf-mpc-paper")
ALLOCATORS = ("pinv", "qp")
NOISES = ("low", "high")
#: Key of the VF-FASA runs with the full inertia matrix (the library default), beside the paper's.
FULL_M = "vf-fasa-full-m"
#: Key of the VF-FASA runs with the momentum observer (beyond the paper, issue 17), beside them.
OBSERVER = "vf-fasa+momentum"
LABELS = {
    "vf-fasa": "VF-FASA",
    "mf-pd": "MF-PD",
    "dc-pd": "DC-PD",
    "vf-mpc": "VF-MPC",
    "vf-mpc-paper": "VF-MPC (paper's horizons, no terminal cost)",
    FULL_M: "VF-FASA, full M",
    OBSERVER: "VF-FASA + observer",
}
REPORT_ROWS = ("vf-fasa", OBSERVER, FULL_M, "mf-pd", "dc-pd", "vf-mpc", "vf-mpc-paper")

#: The paper's numbers (section V, Table III; :mod:`vffasa.paper`); its VF-MPC's numbers stand
#: beside ours and beside the paper-literal statement of it ("vf-mpc-paper") alike.
PAPER = {key: {**values, "vf-mpc-paper": values["vf-mpc"]} for key, values in RESULTS.items()}
PAPER_FAULT = FAULT_RESULTS


#: How far the QP allocator's cone sits inside the ground's in the reproduction: 0, i.e. the
#: paper's μ = 0.5 in the allocation (section IV), on the rigid plant's exact cone
#: (:data:`vffasa.paper.ALLOCATOR_CONE_MARGIN`; a margin is now a fraction *inside* μ).
PAPER_CONE_MARGIN = ALLOCATOR_CONE_MARGIN

#: Controller parameters of the reproduction (:data:`vffasa.paper.CONTROLLER_PARAMS`), the
#: paper-literal VF-MPC with VF-MPC's.
PAPER_CONTROLLER_PARAMS = {**CONTROLLER_PARAMS, "vf-mpc-paper": CONTROLLER_PARAMS["vf-mpc"]}

#: The paper's push (section IV): 100 N lateral (+y) from 1.0 to 1.5 s, in literal newtons. Given
#: explicitly (the ``paper`` scenario's own push is scaled to the robot, by exactly 1 on the
#: three-link crocodile) so a run is written the same way here and in the claim map's cells.
PAPER_PUSH = (0.0, 100.0, 0.0)
