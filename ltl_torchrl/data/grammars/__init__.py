"""Grammar data for ``ltl_torchrl.data.grammar``: one module per grammar (RULES, FRESH, PHRASAL)."""
