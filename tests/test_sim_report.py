"""The report says only what is certified and measured: the grasp points of a 1-D sweep with the bands
between them, and the physics verification's two agreements with the reason of each disagreement."""

from cagejax import report
from cagejax.sim import confusion


def test_certified_points_show_the_unknown_band_and_claim_nothing_between_points():
    values = [0.040, 0.041, 0.042, 0.043, 0.044, 0.045, 0.046]
    verdicts = ["interference", "grasp", "unknown", "grasp", "grasp", "unknown", "cage_only"]
    text = "\n".join(report.certified_points("width", values, verdicts))
    assert "Certified grasps at 3 of the 7 sweep points, `width` from 0.041 to 0.044" in text
    assert "not the values between them" in text
    assert "0.042 (unknown)" in text                                    # the hole inside the range
    assert "- 0.043 to 0.044: grasp (2 points)" in text and "- 0.045: unknown" in text
    assert "- 0.041: grasp\n" in text + "\n" and "- 0.046: cage_only" in text
    # no grasp, or verdicts that do not match the axis: nothing is claimed
    assert report.certified_points("width", values, ["unknown"] * 7) == []
    assert report.certified_points("width", values, None) == []


def _row(c, status, **kw):
    r = {"candidate": c, "test": "push", "direction": 0, "direction_angle": 1.5707963267948966,
         "passed": status in ("held", "squeezed"), "status": status, "max_displacement": 0.004, "max_rotation": 0.0,
         "final_displacement": 0.001, "final_rotation": 0.0, "exceed_time": float("nan"),
         "escape_time": float("nan"), "hold_distance": 0.006, "hold_angle": 0.29, "soft_depth": 0.0001,
         "squeeze_depth": 0.0006}
    return {**r, **kw}


def test_verification_section_reports_both_agreements_and_each_disagreement():
    rows = [_row(0, "held"), _row(1, "displaced", exceed_time=0.42, max_displacement=0.021, final_displacement=0.012),
            _row(2, "held", max_displacement=0.003)]
    conf = confusion(["grasp", "grasp", "not_caged"], rows, ["width=0.044", "width=0.046", "width=0.056"])
    entry = {"backend": "mujoco", "seconds": 1.0, "confusion": conf, "environments": 3, "csv": "verification.csv",
             "plot": "verification.png"}
    text = "\n".join(report.verification_section(entry))
    assert "caged (`grasp` or `cage_only`) ⇔ not escaped: **67%**" in text
    assert "`grasp` ⇔ held or squeezed" in text and "**33%**" in text
    assert "| grasp | 1 | 0 | 1 | 0 | 0 |" in text and "| not_caged | 1 | 0 | 0 | 0 | 0 |" in text
    assert "| geometric verdict | held | squeezed | displaced | escaped | unstable |" in text
    lines = [ln for ln in text.splitlines() if ln.startswith("| width=")]
    assert len(lines) == 3, lines
    assert any("width=0.046" in ln and "push 90°: displaced, beyond the tolerance from 0.42 s" in ln
               and "21.0 mm" in ln and "12.0 mm" in ln and "pressed 0.10 mm deep" in ln
               and "squeezed from 0.60 mm" in ln for ln in lines), lines
    assert sum("width=0.056" in ln for ln in lines) == 2                  # broke both claims
    assert "0 of 1 `not_caged` controls escaped" in text
