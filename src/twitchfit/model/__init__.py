"""The twitch models: vocabulary, exact solutions, features, reachability, mechanics, references."""
