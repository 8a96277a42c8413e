"""mvcap.report: what a run says about itself: quality.json, the self-contained report.html, and the checks that flag a suspect result."""
