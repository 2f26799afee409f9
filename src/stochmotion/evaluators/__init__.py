"""Learned evaluators (SPEC 5): the action classifier of the Inception Score, the real-vs-generated
classifier of Quality, what they read (`inputs`) and the windows Quality compares (`windows`).
`python -m stochmotion.evaluators {action,quality,position-action} ...` trains or applies them alone
(position-action: the classifier of the position protocol's FID, `position_action`).
"""
