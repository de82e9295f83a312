"""Figures, animation and the HTML report, drawn from results (simulated or recorded), and the
paper's tables beside ours."""
