"""The demo's own texts (the demo itself runs in test_readme_example; its fidelity step on
recorded bags in test/analysis/test_one_number.py)."""

from stewart_emulator.analysis.compensate import why_noisy_low_line


def test_the_noisy_low_line_is_explained_by_what_the_sensor_reads():
    for dof in ("surge", "sway", "heave"):
        assert ("accelerometer" in why_noisy_low_line(dof)
                and "(2 pi f)^2" in why_noisy_low_line(dof))
    for dof in ("roll", "pitch", "yaw"):
        assert "gyro" in why_noisy_low_line(dof) and "1/(2 pi f)" in why_noisy_low_line(dof)
