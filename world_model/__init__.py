"""World-model processes: simulator and vision sources (built in a later issue)."""
