"""What the multiamc nodes share: the topic table and QoS, step placement, input guards, parameters, the node base class and main."""
