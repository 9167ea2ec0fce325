"""agents: online policies, RL training, evaluation against DP, reports and the CLI."""
