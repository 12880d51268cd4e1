"""The Pioneer 2 base over P2OS: a sans-IO codec (`codec`, `framer`, `commands`, `models`),
an asyncio client (`client`) and a simulator of the robot's side (`sim`)."""
