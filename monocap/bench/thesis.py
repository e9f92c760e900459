"""The numbers the thesis (B. Wandt 2020) prints, in one place, exactly as printed.

The benchmark modules print these beside their own results (``thesis ...`` rows or ``... thesis``
columns); ``monocap bench all`` pairs them with ours in its summary.  Units are the tables':
Table 4.1 cm (the 3D error e of Eq. 4.26), every other table mm (PCK3D in %).  ``None`` is a
``-`` in the thesis.
"""
from __future__ import annotations

__all__ = ["TABLE_4_1", "TABLE_4_1_NRSFM", "TABLE_4_2", "H36M_ACTIONS", "TABLE_5_1_5_2_5_6", "TABLE_5_3",
           "TABLE_5_5_5_6_SYMMETRY", "MARTINEZ_P1", "MARTINEZ_P2"]

#: Table 4.1: e (Eq. 4.26, cm) on CMU walk / run / jump, rows of the Sec. 4.1 models.
TABLE_4_1: dict[str, dict[str, float | None]] = {"periodic": {"walk": 0.784, "run": 0.968, "jump": None},
             "np (beta=0)": {"walk": 0.295, "run": 0.661, "jump": 1.226},
             "best": {"walk": 0.183, "run": 0.523, "jump": 1.090},
             "np all": {"walk": 0.334, "run": 2.805, "jump": 1.313}}
#: Table 4.1 rows of the prior-free methods [10] (Bregler et al.) and [26] (Gotardo & Martinez).
TABLE_4_1_NRSFM = {"[10]": {"walk": 4.557, "run": 10.821, "jump": 8.531},
                   "[26]": {"walk": 16.359, "run": 11.395, "jump": 17.139}}

#: Table 4.2: PA-MPJPE (mm) per row (Sec. 4.2 "KCS", Sec. 4.1 "4.1", Akhter et al. [2], Gotardo &
#: Martinez [26]) and column (CMU walk35 / jump 13_11, Human3.6M S9/S11 actions and their mean).
TABLE_4_2 = {
    "KCS": {"walk35": 18.94, "jump": 36.50, "h36m walk": 74.44, "h36m dir.": 80.83,
            "h36m pose": 109.28, "h36m photo": 101.76, "h36m mean": 91.58},
    "4.1": {"walk35": 11.22, "jump": 45.49, "h36m walk": 71.54, "h36m dir.": 110.36, "h36m pose": 135.87,
            "h36m photo": 124.52, "h36m mean": 110.57},
    "[2]": {"walk35": 228.68, "jump": 210.14, "h36m walk": 86.76, "h36m dir.": 130.43,
            "h36m pose": 121.33, "h36m photo": 145.44, "h36m mean": 120.99},
    "[26]": {"walk35": 264.75, "jump": 186.70, "h36m walk": 66.70, "h36m dir.": 121.40,
             "h36m pose": 120.56, "h36m photo": 136.30, "h36m mean": 111.24},
}

#: The thesis's column order of the Human3.6M actions in Tables 5.1 / 5.2 / 5.6.
H36M_ACTIONS = ("Directions", "Discussion", "Eating", "Greeting", "Phoning", "Photo", "Posing", "Purchases",
                "Sitting", "SittingDown", "Smoking", "Waiting", "Walking", "WalkDog", "WalkTogether")


def _t(vals, avg):
    return dict(zip(H36M_ACTIONS, vals)) | {"Avg.": avg}


#: Tables 5.1 (MPJPE), 5.2 (PA-MPJPE) and 5.6 (PA-MPJPE, ground-truth 2D + N(0, sigma) px) per
#: action and "Avg.", mm, keyed "TABLE ROW".
TABLE_5_1_5_2_5_6 = {
    "5.2 RepNet": _t([53.0, 58.3, 59.6, 66.5, 72.8, 71.0, 56.7, 69.6, 78.3, 95.2, 66.6, 58.5, 63.2, 57.5, 49.9], 65.1),
    "5.2 RepNet-noKCS": _t([63.1, 67.4, 71.5, 78.5, 85.9, 82.6, 70.8, 82.7, 92.2, 116.6, 77.6, 72.2, 65.3, 73.2, 69.6],
                           77.9),
    "5.2 RepNet+2DGT": _t([33.6, 38.8, 32.6, 37.5, 36.0, 44.1, 37.8, 34.9, 39.2, 52.0, 37.5, 39.8, 34.1, 40.3, 34.9],
                          38.2),
    "5.1 RepNet": _t([77.5, 85.2, 82.7, 93.8, 93.9, 101.0, 82.9, 102.6, 100.5, 125.8, 88.0, 84.8, 72.6, 78.8, 79.0],
                     89.9),
    "5.1 RepNet+2DGT": _t([50.0, 53.5, 44.7, 51.6, 49.0, 58.7, 48.8, 51.3, 51.1, 66.0, 46.6, 50.6, 42.5, 38.8, 60.4],
                          50.9),
    "5.6 +N(0,5)": _t([54.0, 56.8, 52.7, 56.5, 54.4, 59.7, 55.7, 54.1, 56.3, 68.5, 56.1, 58.7, 57.6, 56.7, 55.3], 56.9),
    "5.6 +N(0,10)": _t([70.4, 72.2, 72.8, 75.1, 70.2, 84.1, 68.4, 89.3, 74.0, 94.1, 68.3, 74.3, 67.7, 73.5, 70.0],
                       74.9),
    "5.6 +N(0,15)": _t([86.3, 88.0, 87.5, 89.9, 84.0, 98.1, 84.0, 104.2, 87.4, 107.7, 82.3, 89.3, 85.1, 89.0, 86.0],
                       89.9),
    "5.6 +N(0,20)": _t([101.6, 103.0, 101.6, 104.5, 97.5, 112.2, 99.3, 118.1, 100.9, 121.5, 95.9, 104.0, 101.6, 104.7,
                        102.3], 104.6),
}
#: Table 5.3: (mean, median PA-MPJPE mm, PCK3D@150 %) from Stacked-Hourglass ("SH") and ground-truth 2D.
TABLE_5_3 = {"SH": (65.1, 60.0, 93.0), "GT": (38.2, 36.0, 98.6)}
#: Tables 5.5 / 5.6: symmetry error (mean, std, max; mm) of RepNet, RepNet-noKCS, RepNet+2DGT and of
#: the ground-truth-2D model under N(0, sigma) px noise (keyed by sigma).
TABLE_5_5_5_6_SYMMETRY = {"KCS": (8.2, 3.8, 20.5), "noKCS": (31.9, 9.3, 61.3), "GT": (6.2, 3.7, 20.8),
                          5: (9.6, 4.0, 25.0), 10: (13.0, 3.8, 24.2), 15: (17.6, 4.2, 32.1), 20: (22.7, 4.5, 37.5)}
#: Tables 5.1 / 5.2 rows of Martinez et al. [51] (supervised, SH detections), per action + average (mm).
MARTINEZ_P1 = (53.3, 60.8, 62.9, 62.7, 86.4, 82.4, 57.8, 58.7, 81.9, 99.8, 69.1, 63.9, 50.9, 67.1, 54.8, 67.5)
MARTINEZ_P2 = (44.8, 52.0, 44.4, 50.5, 61.7, 59.4, 45.1, 41.9, 66.3, 77.6, 54.0, 58.8, 35.9, 49.0, 40.7, 52.1)
