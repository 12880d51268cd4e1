"""Hardware vocabulary: P2OS, LMS200 and cameras, each with a sans-IO codec, an asyncio client
and a simulator of the device's side. Imports nothing from csfd, planners or teamnet."""
