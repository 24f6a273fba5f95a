"""The book's figures: the robot (Figs. 1 and 6), collocation, shooting (Figs. 3 and 4), the objectives (Figs. 5, 6)."""
