"""The paper's Tables 2 and 3, copied as printed (Zhou, Shi, Zhang, Drones 2024, 8(11), 675).

The extracted text labels the row groups of *both* tables "UAV Count 11 / 15 / 19".  That is right
for neither table's rows in Table 2: its caption ("different numbers of UAVs") and section 4.2.1
("3, 5, and 7 UAVs in a fixed no-fly zone scenario") make its groups 3, 5 and 7 UAVs; Table 3's
groups are 11, 15 and 19 no-fly zones (section 4.2.2, 5 UAVs).  ``printed_label`` keeps the label
as printed, ``label`` says what the group is.  Numbers are as printed, including Table 2's GWO
runtime for the first group, ``316.16`` s, ten times below its neighbours (likely a dropped digit,
3316.16; not corrected here).  Path lengths are in map cells, runtimes in seconds of MATLAB
R2021b on an i9-13900H laptop.
"""

from __future__ import annotations

METRICS = ("path_length", "runtime_s", "nfz_crossings", "collisions")
METRIC_LABELS = {
    "path_length": "Average path length",
    "runtime_s": "Average runtime (s)",
    "nfz_crossings": "Average no-fly zone crossings",
    "collisions": "Average number of collisions",
}
ALGOS = ("abc", "pso", "gwo", "mp-gwo", "ni-gwo")  # the paper's column order
ALGO_LABELS = {"abc": "ABC", "pso": "PSO", "gwo": "GWO", "mp-gwo": "MP-GWO", "ni-gwo": "NI-GWO"}


def _group(printed: str, label: str, scenario: str, rows: dict[str, tuple[float, ...]]) -> dict:
    return {"printed_label": printed, "label": label, "scenario": scenario,
            "values": {m: dict(zip(ALGOS, rows[m])) for m in METRICS}}


#: Table 2: five algorithms under different numbers of UAVs (rows printed as "11", "15", "19")
TABLE2 = (
    _group("11", "3 UAVs", "paper-3uav-v-11nfz", {
        "path_length": (1303.48, 1227.46, 1203.40, 1125.30, 1095.43),
        "runtime_s": (4542.12, 4003.43, 316.16, 3583.52, 3113.67),
        "nfz_crossings": (0.19, 0.17, 0.04, 0.03, 0.01),
        "collisions": (0.21, 0.19, 0.23, 0.02, 0.05),
    }),
    _group("15", "5 UAVs", "paper-5uav-v-11nfz", {
        "path_length": (1365.98, 1320.64, 1160.35, 1117.56, 1018.34),
        "runtime_s": (4735.01, 4353.68, 4090.96, 4372.78, 3189.37),
        "nfz_crossings": (0.35, 0.48, 0.07, 0.09, 0.04),
        "collisions": (0.32, 0.28, 0.24, 0.13, 0.03),
    }),
    _group("19", "7 UAVs", "paper-7uav-v-11nfz", {
        "path_length": (1393.48, 1372.46, 1249.71, 1275.93, 1209.23),
        "runtime_s": (6080.17, 5895.43, 3797.02, 5741.34, 4442.91),
        "nfz_crossings": (0.62, 0.56, 0.65, 0.56, 0.25),
        "collisions": (0.51, 0.46, 0.63, 0.26, 0.10),
    }),
)

#: Table 3: five algorithms under different numbers of no-fly zones (5 UAVs)
TABLE3 = (
    _group("11", "11 NFZ", "paper-5uav-v-11nfz", {
        "path_length": (1401.23, 1399.02, 1318.92, 1469.65, 1178.80),
        "runtime_s": (5934.12, 5732.01, 5730.73, 5899.78, 4042.68),
        "nfz_crossings": (0.45, 0.51, 0.19, 0.11, 0.06),
        "collisions": (0.42, 0.39, 0.38, 0.26, 0.05),
    }),
    _group("15", "15 NFZ", "paper-5uav-v-15nfz", {
        "path_length": (1422.06, 1421.01, 1399.15, 1479.32, 1208.65),
        "runtime_s": (6722.76, 6123.25, 5984.46, 6514.98, 6001.99),
        "nfz_crossings": (0.66, 0.59, 0.57, 0.45, 0.17),
        "collisions": (0.60, 0.51, 0.45, 0.33, 0.12),
    }),
    _group("19", "19 NFZ", "paper-5uav-v-19nfz", {
        "path_length": (1471.56, 1450.09, 1444.32, 1499.66, 1352.49),
        "runtime_s": (8243.68, 7777.19, 6203.58, 7801.10, 6101.55),
        "nfz_crossings": (0.78, 0.66, 0.63, 0.59, 0.19),
        "collisions": (0.68, 0.59, 0.47, 0.41, 0.21),
    }),
)

#: which table reproduces which experiment
TABLES = {"uav-count": ("Table 2", TABLE2), "nfz-count": ("Table 3", TABLE3)}
