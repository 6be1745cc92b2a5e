"""Evaluation against ground truth: trajectory metrics (pure core), reports and plots
(edges); sign perception on a sign-image set (perception_rows: pure; perception,
detection_analysis: edges; perception_table: the printing)."""
