"""`groundstation tune`: the Ziegler-Nichols experiment flown on a vehicle (`experiment`)
and the rules that turn its ultimate point into PID gains (`rules`)."""
