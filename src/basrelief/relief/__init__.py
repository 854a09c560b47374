"""One photo's relief, assembled from the stages: the photo read at the size it needs, the subject located and
framed, the front end (NPR, relighting), the shape method, the edge a die can strike, and the framing."""
