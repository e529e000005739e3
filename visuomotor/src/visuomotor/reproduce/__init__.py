"""The paper's experiments as library code, above the learners: pose pretraining
(`pose`), the Section 5.2 pipeline (`pipeline`), the comparison with prior methods
(`comparison`: spec, run, report) and the iLQG-with-the-true-model line (`ilqg_line`).
The CLI's commands are thin wrappers of these."""
